"""Every plot of pmfc.plot renders to a PNG image that is not blank."""

from __future__ import annotations

import numpy as np
import pytest

import pmfc

plot = pytest.importorskip("pmfc.plot")
matplotlib = pytest.importorskip("matplotlib", reason="pmfc.plot needs matplotlib (extra 'plot')")
matplotlib.use("Agg")


@pytest.fixture(scope="module")
def arm26():
    return pmfc.load_model("arm26")


@pytest.fixture(scope="module")
def task(arm26):
    q = np.radians([0.0, 90.0])
    return q, arm26.joint_torques(q, hand_force=[0.0, -19.8, 0.0])


@pytest.fixture(scope="module")
def system(arm26):
    return pmfc.load_orthosis("odemis2018").attach(arm26)


def saved_image(fig, path):
    """Save ``fig`` as a PNG and read it back: (height, width, channels) floats."""
    import matplotlib.image
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=60)
    plt.close(fig)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    return matplotlib.image.imread(path)


def assert_drawn(img):
    assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50 and img.shape[2] in (3, 4)
    rgb = img[..., :3].reshape(-1, 3)
    assert np.ptp(rgb, axis=0).max() > 0.2, "the image is a single colour"
    assert len(np.unique(rgb, axis=0)) > 10


def test_muscle_forces(arm26, task, tmp_path):
    ax = plot.muscle_forces(pmfc.estimate(arm26, *task))
    assert_drawn(saved_image(ax.figure, tmp_path / "forces.png"))


def test_rate_of_change(arm26, task, tmp_path):
    ax = plot.rate_of_change(pmfc.plan(arm26, *task, {"BIClong": 0.5}))
    assert_drawn(saved_image(ax.figure, tmp_path / "rate.png"))


def test_feasibility_map(arm26, tmp_path):
    g = np.linspace(0.85, 1.15, 7)
    res = pmfc.sweep(arm26, postures=np.radians([0.0, 90.0]), loads=19.8, targets={"BIClong": g, "TRIlat": g},
                     device=pmfc.load_device("orthosis4"))
    ax = plot.feasibility_map(res)
    assert_drawn(saved_image(ax.figure, tmp_path / "map.png"))


def test_simulation_with_mode_switches_and_muscle_forces(system, tmp_path):
    from pmfc.control import Mode, SinusoidalExercise
    from pmfc.simulation import feedforward_muscle_forces, simulate

    ex = SinusoidalExercise(center=np.radians([15.0, 60.0]), amplitude=np.radians([10.0, 30.0]), frequency=0.5,
                            phase=[0.0, np.pi / 2])
    modes = [(0.0, Mode.normal()), (0.5, Mode.assistive(3)), (1.0, Mode.resistive(3))]
    t = np.linspace(0.0, 1.5, 76)
    forces = feedforward_muscle_forces(system, ex, t, modes=modes)
    r = simulate(system, ex, duration=1.5, muscle_forces=forces, modes=modes, dt=0.02)
    axs = plot.simulation(r)
    assert len(axs) == 4
    labels = [t.get_text().strip() for t in axs[0].texts]
    assert labels == list(r.modes) and len(axs[0].lines) >= 4
    assert axs[2].get_ylabel() == "motor torque [N·m]" and axs[3].get_ylabel() == "muscle force [N]"
    assert_drawn(saved_image(axs[0].figure, tmp_path / "simulation.png"))
    # A passive arm (no muscle forces): three panels; too few axes given is an error.
    passive = simulate(system, ex, duration=0.2, dt=0.02)
    assert len(plot.simulation(passive)) == 3
    import matplotlib.pyplot as plt

    _, one = plt.subplots()
    with pytest.raises(ValueError, match="needs 3 axes"):
        plot.simulation(passive, axes=[one])
    plt.close("all")


def test_check_result(arm26, task, system, tmp_path):
    c = pmfc.check(pmfc.plan(arm26, *task, {"BIClong": 0.8}, device=system), orthosis=system, duration=0.5)
    axs = plot.check_result(c)
    assert len(axs) == 2 and "check passed" in axs[0].get_title()
    assert_drawn(saved_image(axs[0].figure, tmp_path / "check.png"))
