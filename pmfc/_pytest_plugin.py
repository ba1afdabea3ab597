"""pmfc's pytest plugin: fixtures for the bundled models, devices and orthoses.

Registered as the ``pmfc`` entry point of the ``pytest11`` group, so pytest loads it in
any environment where pmfc is installed (``pytest -p no:pmfc`` turns it off). Loading
it imports the ``pmfc`` package (a second or two, once per pytest run); the bundled
files are read only when a test asks for a fixture that needs them.

Fixtures (all session-scoped, and cached by pmfc: the same objects for every test, so a test
that changes one (its metadata, an attribute) changes it for the tests after it):

``pmfc_models``
    :func:`pmfc.load_model`: ``pmfc_models("upper_limb")`` is a bundled model.
``pmfc_arm26``, ``pmfc_upper_limb``
    The bundled ``arm26`` (2 joints, 6 muscles) and ``upper_limb`` models.
``pmfc_device``
    :func:`pmfc.load_device`: ``pmfc_device("orthosis4")`` is a bundled device.
``pmfc_orthosis``
    :func:`pmfc.load_orthosis`: ``pmfc_orthosis("odemis2018")``, not yet attached.

The assertions that go with them are in :mod:`pmfc.testing`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from pmfc.device import Device
    from pmfc.model import Model
    from pmfc.orthosis import Orthosis


@pytest.fixture(scope="session")
def pmfc_models() -> Callable[[str], Model]:
    """:func:`pmfc.load_model`, to load a bundled model by name (:func:`pmfc.list_models`)."""
    from pmfc.bundled import load_model

    return load_model


@pytest.fixture(scope="session")
def pmfc_arm26(pmfc_models: Callable[[str], Model]) -> Model:
    """The bundled ``arm26`` model (shoulder elevation and elbow flexion, 6 muscles)."""
    return pmfc_models("arm26")


@pytest.fixture(scope="session")
def pmfc_upper_limb(pmfc_models: Callable[[str], Model]) -> Model:
    """The bundled ``upper_limb`` model."""
    return pmfc_models("upper_limb")


@pytest.fixture(scope="session")
def pmfc_device() -> Callable[[str], Device]:
    """:func:`pmfc.load_device`, to load a bundled device by name (:func:`pmfc.list_devices`)."""
    from pmfc.bundled import load_device

    return load_device


@pytest.fixture(scope="session")
def pmfc_orthosis() -> Callable[[str], Orthosis]:
    """:func:`pmfc.load_orthosis`, to load a bundled orthosis by name (:func:`pmfc.list_orthoses`)."""
    from pmfc.bundled import load_orthosis

    return load_orthosis
