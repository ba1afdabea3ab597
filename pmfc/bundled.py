"""Bundled data: models and devices shipped with pmfc (``data/models/*.json``, ``data/devices/*.json``).

In a wheel the repository's ``data/`` folder is installed as ``pmfc/_data``; in a
source checkout (editable install) it is read from ``data/`` beside the package.
"""

from __future__ import annotations

import json
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import UnknownNameError
from .model import Model

if TYPE_CHECKING:
    from .device import Device

__all__ = ["data_dir", "list_models", "load_model", "model_path", "list_devices", "load_device", "device_path"]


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


def _model_files() -> dict[str, Path]:
    return {p.stem: p for p in sorted((data_dir() / "models").glob("*.json"))}


def list_models() -> list[str]:
    """Names of the bundled models, for :func:`load_model`."""
    return list(_model_files())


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
    files = _model_files()
    if name not in files:
        raise UnknownNameError("model", name, list(files))
    return files[name]


@lru_cache(maxsize=None)
def _load_cached(name: str) -> Model:
    return Model.from_file(model_path(name))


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
    return _load_cached(name)


def model_info(name: str) -> dict:
    """The metadata block (source, licence, credits, fit accuracy) of a bundled model."""
    return json.loads(model_path(name).read_text()).get("metadata", {})


def _device_files() -> dict[str, Path]:
    return {p.stem: p for p in sorted((data_dir() / "devices").glob("*.json"))}


def list_devices() -> list[str]:
    """Names of the bundled devices, for :func:`load_device`."""
    return list(_device_files())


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
    files = _device_files()
    if name not in files:
        raise UnknownNameError("device", name, list(files))
    return files[name]


@lru_cache(maxsize=None)
def _load_device_cached(name: str) -> Device:
    from .io.devicefile import read_device

    return read_device(device_path(name))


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
    return _load_device_cached(name)
