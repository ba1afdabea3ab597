"""Bundled data shipped with pmfc: models, devices and orthoses (``data/{models,devices,orthoses}/*.json``).

Each kind has the same three functions: ``list_<kind>s()`` (the names), ``<kind>_path(name)``
(the file; an unknown name raises :class:`~pmfc.errors.UnknownNameError` with the close
matches) and ``load_<kind>(name)`` (read once, then the same object on every call).

In a wheel the repository's ``data/`` folder is installed as ``pmfc/_data``; in a
source checkout (editable install) it is read from ``data/`` beside the package.

The file readers do not look models up themselves: a device file that names its model
is read with a model resolver. :func:`load_device` hands the reader :func:`load_model`,
and importing this module makes :func:`load_model` the readers' default resolver
(:func:`pmfc.io.devicefile.set_default_model_resolver`), so that
``pmfc.io.devicefile.read_device(path)`` attaches a device to the bundled model it names.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import PmfcTypeError, UnknownNameError
from .io.devicefile import read_device, set_default_model_resolver
from .model import Model

if TYPE_CHECKING:
    from .device import Device
    from .orthosis import Orthosis

__all__ = [
    "data_dir", "list_models", "load_model", "model_path", "list_devices", "load_device", "device_path",
    "list_orthoses", "load_orthosis", "orthosis_path",
]


def data_dir() -> Path:
    """The folder that holds pmfc's bundled data."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "_data", here.parent / "data"):
        if (candidate / "models").is_dir():
            return candidate
    raise FileNotFoundError(
        f"pmfc's bundled data is missing: looked in {here / '_data'} and {here.parent / 'data'}; "
        "reinstall pmfc (pip install .)"
    )


def _files(folder: str) -> dict[str, Path]:
    """The bundled files of one kind (``data_dir() / folder / *.json``), by stem."""
    return {p.stem: p for p in sorted((data_dir() / folder).glob("*.json"))}


def _path(kind: str, folder: str, name: str) -> Path:
    files = _files(folder)
    reader = {"models": "pmfc.Model.from_file", "devices": "pmfc.io.devicefile.read_device",
              "orthoses": "pmfc.io.orthosisfile.read_orthosis"}.get(folder, "its reader")
    if not isinstance(name, str):
        how = f"; to read a file, use {reader}" if isinstance(name, (os.PathLike, bytes)) else ""
        raise PmfcTypeError(f"a bundled {kind} is named by a string (one of {sorted(files)}), got "
                            f"{type(name).__name__} {name!r:.80}{how}")
    if name not in files:
        looks_like_path = (os.sep in name or "/" in name or name.lower().endswith(".json")
                           or (os.altsep is not None and os.altsep in name))
        hint = (f"{name!r} looks like a path, not a bundled name: to read a file, use {reader}"
                if looks_like_path else "")
        raise UnknownNameError(kind, name, list(files), hint=hint)
    return files[name]


@lru_cache(maxsize=None)
def _load(folder: str, name: str) -> Any:
    """Read a bundled file once (by the reader of its kind); the same object on every later call."""
    if folder == "models":
        return Model.from_file(model_path(name))
    if folder == "devices":
        return read_device(device_path(name), resolve_model=load_model)
    from .io.orthosisfile import read_orthosis

    return read_orthosis(orthosis_path(name))


def list_models() -> list[str]:
    """Names of the bundled models, for :func:`load_model`."""
    return list(_files("models"))


def model_path(name: str) -> Path:
    """Path of a bundled model file.

    Parameters
    ----------
    name : str
        One of :func:`list_models` (for example ``"arm26"``).

    Returns
    -------
    Path
        The model's JSON file in :func:`data_dir`.

    Raises
    ------
    UnknownNameError
        For an unknown name (a ``KeyError``), with the close matches.
    FileNotFoundError
        If pmfc's bundled data is missing.
    """
    return _path("model", "models", name)


def load_model(name: str) -> Model:
    """Load a bundled model by name.

    Parameters
    ----------
    name : str
        One of :func:`list_models` (for example ``"arm26"``).

    Returns
    -------
    Model
        The model. Models are immutable, so repeated calls return the same object.
    """
    return _load("models", name)


set_default_model_resolver(load_model)  # what a device file's "model" names: a bundled model


def model_info(name: str) -> dict:
    """The metadata block (source, licence, credits, fit accuracy) of a bundled model."""
    return json.loads(model_path(name).read_text()).get("metadata", {})


def list_devices() -> list[str]:
    """Names of the bundled devices, for :func:`load_device`."""
    return list(_files("devices"))


def device_path(name: str) -> Path:
    """Path of a bundled device file.

    Parameters
    ----------
    name : str
        One of :func:`list_devices` (for example ``"orthosis4"``).

    Returns
    -------
    Path
        The device's JSON file in :func:`data_dir`.

    Raises
    ------
    UnknownNameError
        For an unknown name, with the close matches.
    """
    return _path("device", "devices", name)


def load_device(name: str) -> Device:
    """Load a bundled device by name.

    Parameters
    ----------
    name : str
        One of :func:`list_devices` (for example ``"orthosis4"``).

    Returns
    -------
    Device
        The device, attached to the bundled model it names (``device.model``) or to its
        own skeleton. Repeated calls return the same object.
    """
    return _load("devices", name)


def list_orthoses() -> list[str]:
    """Names of the bundled orthoses, for :func:`load_orthosis`."""
    return list(_files("orthoses"))


def orthosis_path(name: str) -> Path:
    """Path of a bundled orthosis file: ``data_dir() / "orthoses" / (name + ".json")``.

    The format (``pmfc-orthosis``) is described in ``data/orthoses/README.md``; an
    unknown ``name`` raises :class:`~pmfc.errors.UnknownNameError` with the close ones.

    Parameters
    ----------
    name : str
        One of :func:`list_orthoses` (for example ``"odemis2018"``).
    """
    return _path("orthosis", "orthoses", name)


def load_orthosis(name: str) -> Orthosis:
    """The bundled orthosis ``name``, not yet attached to a model (``orthosis.attach(model)``).

    Its methods do not change an orthosis, so repeated calls return the same object.

    Parameters
    ----------
    name : str
        One of :func:`list_orthoses` (for example ``"odemis2018"``).
    """
    return _load("orthoses", name)
