"""The ``pmfc`` command line (pmfc.cli) without OpenSim."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

import pmfc
from pmfc.cli import build_parser, main


def test_help_and_version(capsys):
    assert main(["--help"]) == 0
    assert "import-osim" in capsys.readouterr().out
    assert main(["--version"]) == 0
    assert "pmfc" in capsys.readouterr().out
    assert main(["import-osim", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--hand-marker" in out and "-o OUT.json" in out


def test_usage_errors_return_2(capsys):
    assert main([]) == 2
    assert main(["no-such-command"]) == 2
    assert main(["import-osim"]) == 2  # FILE.osim is required
    capsys.readouterr()


def test_parser_has_one_subcommand_per_registrar():
    parser = build_parser()
    args = parser.parse_args(["import-osim", "x.osim", "-o", "y.json", "--hand-marker", "m"])
    assert args.command == "import-osim" and args.hand_marker == "m"
    assert str(args.osim) == "x.osim" and str(args.output) == "y.json"
    assert callable(args.func)


def test_missing_opensim_gives_install_hint(monkeypatch, tmp_path, capsys):
    osim_file = tmp_path / "m.osim"
    osim_file.write_text("<OpenSimDocument/>")
    monkeypatch.setitem(sys.modules, "opensim", None)  # makes `import opensim` fail
    from pmfc.io import opensim as po

    with pytest.raises(ImportError, match=r"pip install 'pmfc\[opensim\]'"):
        po.load(osim_file)
    assert main(["import-osim", str(osim_file)]) == 1
    assert "pmfc[opensim]" in capsys.readouterr().err


def test_missing_file_is_reported(tmp_path, capsys):
    pytest.importorskip("opensim", reason="reaching the file check needs the 'opensim' package")
    assert main(["import-osim", str(tmp_path / "absent.osim")]) == 1
    assert "absent.osim" in capsys.readouterr().err


# -- models and estimate -------------------------------------------------------------
def test_models_lists_arm26(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert "arm26" in out and "r_elbow_flex" in out and "BRA" in out
    assert main(["models", "--json"]) == 0
    import json

    rows = json.loads(capsys.readouterr().out)
    assert any(r["name"] == "arm26" and "BIClong" in r["muscles"] for r in rows)


def test_estimate_matches_library(capsys):
    import json

    import numpy as np

    import pmfc

    assert main(["estimate", "--model", "arm26", "--posture", "shoulder=0,elbow=90",
                 "--hand-load", "19.8", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    est = pmfc.estimate(model, q, model.joint_torques(q, hand_force=[0, -19.8, 0]))
    np.testing.assert_allclose(list(out["forces_N"].values()), est.forces, atol=1e-9)
    assert out["certified"] and out["hand_force_N"] == [0.0, -19.8, 0.0]
    assert main(["estimate", "--posture", "r_elbow_flex=90", "--hand-load", "19.8"]) == 0
    text = capsys.readouterr().out
    assert "BIClong" in text and "KKT certified" in text
    assert main(["estimate", "--posture", "elbow=90", "--csv"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "muscle,force_N,activation,fmax_N" and len(lines) == 7


def test_estimate_errors_exit_1_with_reasons(capsys):
    assert main(["estimate", "--posture", "r=90"]) == 1
    assert "did you mean 'r_shoulder_elev', 'r_elbow_flex'" in capsys.readouterr().err
    assert main(["estimate", "--posture", "elbow=300"]) == 1
    err = capsys.readouterr().err
    assert "'r_elbow_flex'" in err and "outside its range" in err
    assert main(["estimate", "--posture", "elbow=90", "--hand-load", "5000"]) == 1
    assert "short by" in capsys.readouterr().err
    assert main(["estimate", "--posture", "elbow=ninety"]) == 2  # malformed: a usage error
    assert "argument --posture: 'elbow' needs a number" in capsys.readouterr().err
    assert main(["estimate", "--model", "arm62"]) == 1
    assert "did you mean" in (err := capsys.readouterr().err) and "'arm26'" in err  # 'arm2d' is close too


def test_estimate_torque_on_model_file_without_dynamics(tmp_path, capsys):
    import numpy as np

    import pmfc

    model = pmfc.Model.from_arrays(np.array([[0.05, 0.01]]), pcsa=[1e-4, 1e-3], coordinates=["elbow"],
                                   muscles=["a", "b"])
    path = tmp_path / "mine.json"
    model.to_file(path)
    assert main(["estimate", "--model", str(path), "--torque", "elbow=10", "--csv"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()[1:]
    assert [float(r.split(",")[1]) for r in rows] == pytest.approx([60.0, 700.0])
    assert main(["estimate", "--model", str(path), "--hand-load", "1"]) == 1
    assert "no skeleton" in capsys.readouterr().err


def test_estimate_plot_writes_png(tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="--plot needs matplotlib (extra 'plot')")
    out = tmp_path / "forces.png"
    assert main(["estimate", "--posture", "elbow=90", "--hand-load", "19.8", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000
    capsys.readouterr()


def test_devices_lists_the_bundled_devices(capsys):
    assert main(["devices"]) == 0
    out = capsys.readouterr().out
    assert "orthosis4: 4 pneumatic muscles on r_shoulder_elev, r_elbow_flex (fits model arm26)" in out
    assert main(["devices", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["ding2008"]["model"] == "upper_limb" and len(rows["ding2008"]["actuators"]) == 8


def test_plan_matches_the_library(capsys, tmp_path):
    args = ["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.9",
            "--device", "orthosis4"]
    assert main(args + ["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    ref = pmfc.plan(model, q, model.joint_torques(q, hand_force=[0.0, -19.8, 0.0]), {"BIClong": 0.9},
                    device=pmfc.load_device("orthosis4"))
    assert out["status"] == "feasible" and out["verified"] is True
    np.testing.assert_allclose(out["tau_assist_Nm"], ref.tau_assist, atol=1e-12)
    np.testing.assert_allclose(list(out["pressures_Pa"].values()), ref.pressures, atol=1e-6)
    png = tmp_path / "fig7.png"
    assert main(args + ["--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "plan: feasible (device orthosis4)" in text and "re-solve check: passed" in text
    assert "kPa" in text and png.stat().st_size > 1000
    # Absolute targets and the nearest plan.
    status = main(["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=250N",
                   "--target", "TRIlat=0.3act", "--relax", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert [t["label"] for t in out["targets"]] == ["250 N", "a=0.3"]
    assert out["targets"][0]["wanted_N"] == 250.0 and out["status"] in ("feasible", "relaxed")
    assert status == (0 if out["status"] == "feasible" else 3) and out["targets_met"] is (status == 0)


def test_plan_errors_name_the_muscle(capsys):
    assert main(["plan", "--target", "BRX=0.5"]) == 1
    assert "did you mean 'BRA'" in capsys.readouterr().err
    assert main(["plan", "--target", "BRA=half"]) == 2
    assert "ratio (0.5), a force (120N) or an activation (0.2act)" in capsys.readouterr().err
    # A negative target is a usage error (status 2), as a value that is not a number is.
    for bad, what in (("BRA=-1", "a ratio must be >= 0"), ("BRA=-5N", "a force [N] must be >= 0"),
                      ("BRA=-0.1act", "an activation must be >= 0")):
        assert main(["plan", "--target", bad]) == 2
        assert what in capsys.readouterr().err
    assert main(["sweep", "--target", "BIClong=-1:1:3"]) == 2
    assert "ratios must be >= 0" in capsys.readouterr().err
    assert main(["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BRA=0.5"]) == 1
    assert "carries no force in the nominal state" in capsys.readouterr().err


def test_plan_weights_are_the_library_weighted_change(capsys):
    args = ["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.9", "--device",
            "orthosis4", "--json"]
    assert main(args + ["--weight", "BICshort=10", "--weight", "BRA=0"]) == 0
    out = json.loads(capsys.readouterr().out)
    model = pmfc.load_model("arm26")
    q = np.radians([0.0, 90.0])
    ref = pmfc.plan(model, q, model.joint_torques(q, hand_force=[0.0, -19.8, 0.0]), {"BIClong": 0.9},
                    device=pmfc.load_device("orthosis4"), nontarget={"BICshort": 10.0, "BRA": 0.0})
    np.testing.assert_allclose(out["tau_assist_Nm"], ref.tau_assist, atol=1e-12)
    assert main(args + ["--weight", "BICshrt=10"]) == 1
    assert "did you mean 'BICshort'" in capsys.readouterr().err
    assert main(args + ["--weight", "BICshort"]) == 2
    assert "argument --weight: expected NAME=W" in capsys.readouterr().err
    assert main(args + ["--weight", "BICshort=2", "--nontarget", "relative"]) == 2
    assert "argument --weight: not allowed with --nontarget relative" in capsys.readouterr().err


def test_demo_runs_the_seed_scenario(capsys, tmp_path):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "three targets on two joints: infeasible" in out
    assert "are inconsistent: 3 free targets but rank(A_T) = 2" in out
    assert "BIClong x0.9 with the pneumatic orthosis4: feasible" in out
    figs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert len(figs) == 6 and all((tmp_path / f).stat().st_size > 1000 for f in figs)


def test_check_simulates_the_plan_on_the_orthosis(capsys):
    assert main(["check", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.8"]) == 0
    out = capsys.readouterr().out
    assert "plan: feasible (the motors of odemis2018)" in out and "check passed" in out
    # An ideal-device plan beyond the elbow motor (20 N·m) fails the check with exit status 3.
    assert main(["check", "--posture", "elbow=90", "--hand-load", "40", "--target", "BIClong=0.05", "--ideal",
                 "--duration", "0.5"]) == 3
    out = capsys.readouterr().out
    assert "check FAILED" in out and "motor torque limit: elbow_flexion (r_elbow_flex) needs" in out


def test_check_plot_draws_the_check(capsys, tmp_path):
    png = tmp_path / "check.png"
    assert main(["check", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.8",
                 "--duration", "0.5", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "check passed" in out and f"wrote {png}" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000


def test_sweep_prints_a_summary_and_writes_the_result_and_the_map(capsys, tmp_path):
    nc, png = tmp_path / "results.nc", tmp_path / "map.png"
    assert main(["sweep", "--model", "arm26", "--posture", "elbow=90", "--hand-load", "19.8",
                 "--target", "BIClong=0.85:1.15:7", "--target", "TRIlat=0.85:1.15:5", "--device", "orthosis4",
                 "-o", str(nc), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "sweep: 35 points over gamma_BIClong (7), gamma_TRIlat (5) (device orthosis4)" in out
    assert "feasible: " in out and "undecided 0" in out and "time: " in out
    res = pmfc.load_sweep(nc)
    assert dict(res["feasible"].sizes) == {"gamma_BIClong": 7, "gamma_TRIlat": 5}
    share = float(res["feasible"].mean())
    assert 0.0 < share < 1.0 and f"({100 * share:.1f} %)" in out
    assert float(res["load"]) == 19.8
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
    # The ideal device: every point of a small grid around the nominal is feasible.
    assert main(["sweep", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.9:1.1:3"]) == 0
    assert "feasible: 3 of 3 (100.0 %)" in capsys.readouterr().out


def test_sweep_errors(capsys):
    assert main(["sweep", "--target", "BIClong=0.8:1.2:x"]) == 2
    assert "argument --target: 'BIClong': expected a ratio range START:STOP:COUNT" in capsys.readouterr().err
    assert main(["sweep", "--target", "BICX=0.8:1.2:3"]) == 1
    assert "did you mean" in capsys.readouterr().err
    assert main(["sweep", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.9:1.1:3",
                 "--plot", "map.png"]) == 1
    assert "the map needs two swept dimensions" in capsys.readouterr().err
    assert main(["sweep", "--posture", "elbow=30:90", "--target", "BIClong=0.9"]) == 2
    assert "expected degrees NAME=DEG or a range START:STOP:COUNT" in capsys.readouterr().err


def test_import_mujoco_errors_name_the_file_and_the_option(capsys, tmp_path):
    assert main(["import-mujoco", str(tmp_path / "none.xml")]) == 1
    assert "none.xml: no such MJCF file" in capsys.readouterr().err
    (tmp_path / "a.xml").write_text("<mujoco/>")
    assert main(["import-mujoco", str(tmp_path / "a.xml"), "--fixed", "finger"]) == 2
    assert "argument --fixed: expected JOINT=DEG,..., got 'finger'" in capsys.readouterr().err


def test_sweep_over_joint_angles_matches_single_plans(capsys, tmp_path):
    """--posture elbow=START:STOP:COUNT sweeps the angle (the issue's "at which elbow angles ...")."""
    png = tmp_path / "angle.png"
    nc = tmp_path / "angle.nc"
    assert main(["sweep", "--posture", "shoulder=0,elbow=20:110:4", "--hand-load", "19.8", "--target",
                 "BIClong=0.8:1.0:3", "--device", "orthosis4", "-o", str(nc), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "sweep: 12 points over q_r_elbow_flex (4), gamma_BIClong (3) (device orthosis4)" in out
    assert "r_elbow_flex 20:110:4°" in out and "the model's dynamics at each posture" in out
    res = pmfc.load_sweep(nc)
    model, device = pmfc.load_model("arm26"), pmfc.load_device("orthosis4")
    for i, deg in enumerate(np.linspace(20, 110, 4)):
        q = np.array([0.0, np.radians(deg)])
        tau = model.joint_torques(q, hand_force=[0.0, -19.8, 0.0])
        for k, ratio in enumerate((0.8, 0.9, 1.0)):
            p = pmfc.plan(model, q, tau, {"BIClong": ratio}, device=device)
            assert bool(res["feasible"].values[i, k]) == p.feasible, (deg, ratio)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_device_file_without_a_model_attaches_to_the_given_one(capsys, tmp_path):
    import pmfc.io.devicefile as df

    doc = df.device_to_dict(pmfc.load_device("orthosis4"))
    del doc["model"]
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(doc))
    assert main(["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.9",
                 "--device", str(path)]) == 0
    assert "plan: feasible" in capsys.readouterr().out
    assert main(["plan", "--model", "upper_limb", "--target", "BRA=0.5", "--device", "orthosis4"]) == 1
    assert "fits model 'arm26', not 'upper_limb'" in capsys.readouterr().err


# -- a name given twice, and other malformed NAME=VALUE options, are usage errors (2) ----
def _usage_error(capsys, argv, *fragments):
    """``main(argv)`` is a usage error: status 2, the usage and argparse's one-line message."""
    assert main(argv) == 2, argv
    captured = capsys.readouterr()
    assert captured.out == ""
    command = argv[0]
    assert captured.err.startswith(f"usage: pmfc {command}"), captured.err
    last = captured.err.strip().splitlines()[-1]
    assert last.startswith(f"pmfc {command}: error: argument "), last
    for f in fragments:
        assert f in last, (f, last)
    return last


@pytest.mark.parametrize("command", ["plan", "check", "sweep"])
def test_a_target_given_twice_is_a_usage_error(capsys, command):
    base = [command, "--posture", "elbow=90", "--hand-load", "19.8"]
    _usage_error(capsys, base + ["--target", "BIClong=0.5", "--target", "BIClo=0.7"],
                 "argument --target: muscle 'BIClong' given twice ('BIClong=0.5' and 'BIClo=0.7')")
    _usage_error(capsys, base + ["--target", "TRIlat=1.1", "--target", "TRIlat=120N"],
                 "muscle 'TRIlat' given twice")


def test_a_range_target_given_twice_is_a_usage_error(capsys):
    _usage_error(capsys, ["sweep", "--hand-load", "19.8", "--target", "BIClong=0.8:1.0:3", "--target",
                          "BIClon=0.9"], "argument --target: muscle 'BIClong' given twice")


@pytest.mark.parametrize("command", ["estimate", "plan", "check", "sweep"])
def test_a_coordinate_given_twice_is_a_usage_error(capsys, command):
    tail = [] if command == "estimate" else ["--target", "BIClong=0.9"]
    _usage_error(capsys, [command, "--posture", "elbow=90,elbow=45", "--hand-load", "19.8"] + tail,
                 "argument --posture: coordinate 'r_elbow_flex' given twice ('elbow=90' and 'elbow=45')")
    _usage_error(capsys, [command, "--posture", "elbow=90,shoulder=0,r_elbow_flex=45"] + tail,
                 "coordinate 'r_elbow_flex' given twice ('elbow=90' and 'r_elbow_flex=45')")
    _usage_error(capsys, [command, "--torque", "elbow=1,r_elbow=2"] + tail,
                 "argument --torque: coordinate 'r_elbow_flex' given twice")


def test_a_swept_coordinate_given_twice_is_a_usage_error(capsys):
    target = ["--target", "BIClong=0.9"]
    _usage_error(capsys, ["sweep", "--posture", "elbow=90,elbow=30:90:3"] + target,
                 "argument --posture: coordinate 'r_elbow_flex' given twice ('elbow=90' and 'elbow=30:90:3')")
    _usage_error(capsys, ["sweep", "--posture", "elbow=30:90:3,r_elbow_flex=20:40:2"] + target,
                 "coordinate 'r_elbow_flex' given twice")


def test_a_weight_given_twice_is_a_usage_error(capsys):
    _usage_error(capsys, ["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.9",
                          "--weight", "BICshort=10", "--weight", "BICsh=2"],
                 "argument --weight: muscle 'BICshort' given twice ('BICshort=10' and 'BICsh=2')")
    _usage_error(capsys, ["sweep", "--hand-load", "19.8", "--target", "BIClong=0.9", "--weight", "BRA=0",
                          "--weight", "BRA=1"], "argument --weight: muscle 'BRA' given twice")


def test_import_mujoco_names_given_twice_are_usage_errors(capsys, tmp_path):
    xml = str(tmp_path / "a.xml")
    (tmp_path / "a.xml").write_text("<mujoco/>")
    _usage_error(capsys, ["import-mujoco", xml, "--fixed", "finger=40,finger=30"],
                 "argument --fixed: joint 'finger' given twice ('finger=40' and 'finger=30')")
    for option in ("--coordinates", "--muscles", "--flip"):
        _usage_error(capsys, ["import-mujoco", xml, option, "elbow,shoulder,elbow"],
                     f"argument {option}: name 'elbow' given twice")
        _usage_error(capsys, ["import-mujoco", xml, option, "shoulder,elbow,"], f"argument {option}: empty name")
    _usage_error(capsys, ["import-mujoco", xml, "--fixed", "finger="], "'finger' has no value")
    _usage_error(capsys, ["import-mujoco", xml, "--fixed", "finger=40,"], "empty item in 'finger=40,'")
    _usage_error(capsys, ["import-mujoco", xml, "--fixed", "finger=bent"], "'finger' needs a number (degrees)")


@pytest.mark.parametrize(("posture", "fragment"), [
    ("elbow=", "'elbow' has no value (degrees) in 'elbow='"),
    ("elbow", "expected NAME=VALUE,..., got 'elbow'"),
    ("=90", "expected NAME=VALUE,..., got '=90'"),
    ("elbow=90,", "empty item in 'elbow=90,' (a trailing or doubled comma?)"),
    ("shoulder=0,,elbow=90", "empty item"),
    ("", "expected NAME=VALUE,..., got ''"),
    ("elbow=nan", "'elbow' needs a finite number (degrees), got 'nan'"),
])
def test_malformed_posture_is_a_usage_error(capsys, posture, fragment):
    _usage_error(capsys, ["estimate", "--posture", posture], "argument --posture: " + fragment)


def test_other_malformed_values_are_usage_errors(capsys):
    _usage_error(capsys, ["plan", "--target", "BIClong="], "argument --target: 'BIClong' has no value")
    _usage_error(capsys, ["plan", "--target", "=0.5"], "argument --target: expected NAME=RATIO")
    _usage_error(capsys, ["plan", "--target", "BIClong"], "argument --target: expected NAME=RATIO")
    _usage_error(capsys, ["plan", "--target", "BIClong=act"], "a ratio (0.5), a force (120N)")
    _usage_error(capsys, ["plan", "--target", "BIClong=0.9", "--weight", "BRA="], "argument --weight: expected NAME=W")
    _usage_error(capsys, ["estimate", "--torque", "elbow=1,"], "argument --torque: empty item")
    _usage_error(capsys, ["estimate", "--hand-force", "0,-19.8"], "argument --hand-force: expected three numbers")
    _usage_error(capsys, ["estimate", "--hand-force", "0,-19.8,0,"], "argument --hand-force: expected three numbers")
    _usage_error(capsys, ["estimate", "--hand-load", "nan"], "argument --hand-load: expected a finite number")
    _usage_error(capsys, ["estimate", "--hand-load", "x"], "argument --hand-load: invalid float value: 'x'")
    _usage_error(capsys, ["estimate", "--torque", "elbow=1", "--hand-load", "5"],
                 "argument --torque: not allowed with --hand-load/--hand-force")
    _usage_error(capsys, ["sweep", "--posture", "elbow=30:90:0", "--target", "BIClong=0.9"],
                 "argument --posture: 'elbow': expected degrees NAME=DEG or a range START:STOP:COUNT")
    _usage_error(capsys, ["sweep", "--target", "BIClong=0.8:1.2"], "expected a ratio range START:STOP:COUNT")


def test_names_the_model_rejects_stay_errors_of_status_1(capsys):
    """A well-formed name that is unknown or ambiguous is the model's verdict: status 1."""
    assert main(["plan", "--target", "BIC=0.5"]) == 1  # BIClong or BICshort
    assert "did you mean" in capsys.readouterr().err
    assert main(["estimate", "--posture", "knee=90"]) == 1
    assert "pmfc estimate: error:" in capsys.readouterr().err


# -- pmfc plan's exit status says whether the targets are met ----------------------------
_TASK = ["plan", "--posture", "elbow=90", "--hand-load", "19.8"]
_THREE = ["--target", "BIClong=0.5", "--target", "TRIlat=1.3", "--target", "TRImed=0.7"]


def test_plan_feasible_exits_0_with_targets_met(capsys):
    assert main(_TASK + ["--target", "BIClong=0.9", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "feasible" and out["targets_met"] is True and out["verified"] is True
    assert out["re_solve_check"]["of"] == "plan" and out["re_solve_check"]["passed"] is True
    assert main(_TASK + ["--target", "BIClong=0.9"]) == 0
    text = capsys.readouterr().out
    assert "re-solve check: passed" in text and "not a pass" not in text


def test_plan_infeasible_exits_3_and_does_not_read_as_a_pass(capsys):
    args = _TASK + ["--target", "BIClong=0.5", "--device", "orthosis4"]
    assert main(args) == 3
    text = capsys.readouterr().out
    assert "plan: infeasible (device orthosis4): the targets cannot be met" in text
    assert "re-solve check: passed" not in text
    assert "nearest plan's re-solve check: its forces are the wearer's optimum" in text
    assert "the targets are NOT met" in text
    assert "not a pass: the plan is infeasible, the targets are not met (exit status 3)" in text
    assert main(args + ["--json"]) == 3
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "infeasible" and out["feasible"] is False
    assert out["targets_met"] is False and out["verified"] is False
    check = out["re_solve_check"]
    assert check["of"] == "nearest plan" and check["passed"] is True and "not met" in check["means"]
    assert check["target_error"] > 0.1
    # The three targets on two joints, without --relax: infeasible too.
    assert main(_TASK + _THREE) == 3
    assert "plan: infeasible (ideal device)" in capsys.readouterr().out


def test_plan_relaxed_exits_3_and_does_not_read_as_a_pass(capsys):
    assert main(_TASK + _THREE + ["--relax"]) == 3
    text = capsys.readouterr().out
    assert "plan: relaxed (ideal device): the nearest plan, the targets are NOT met" in text
    assert "re-solve check: passed" not in text
    assert "not a pass: the plan is relaxed, the targets are not met (exit status 3)" in text
    assert main(_TASK + _THREE + ["--relax", "--json"]) == 3
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "relaxed" and out["targets_met"] is False and out["verified"] is False
    assert out["re_solve_check"]["of"] == "nearest plan" and out["re_solve_check"]["passed"] is True
    # With a device: the nearest plan's actuator forces say the targets are not met.
    assert main(_TASK + ["--target", "BIClong=0.5", "--device", "orthosis4", "--relax"]) == 3
    assert "actuator forces of the nearest plan (the targets are not met):" in capsys.readouterr().out


def test_check_exits_3_for_a_plan_that_is_not_feasible(capsys):
    assert main(["check", "--posture", "elbow=90", "--hand-load", "19.8", "--duration", "0.2", "--ideal"]
                + _THREE) == 3
    out = capsys.readouterr().out
    assert "plan: infeasible (ideal device)" in out and "check FAILED" in out


@pytest.mark.parametrize("command", ["models", "devices", "estimate", "plan", "check", "sweep", "demo",
                                     "import-osim", "import-mujoco"])
def test_every_help_lists_the_exit_statuses(capsys, command):
    assert main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert "exit status:" in out and "\n  0 " in out and "\n  1 an error" in out and "\n  2 a usage error" in out
    if command in ("plan", "check"):
        assert "\n  3 " in out


def test_top_level_help_lists_the_exit_statuses(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "exit status:" in out
    assert all(f"\n  {k} " in out for k in "0123")


def test_a_verdict_without_any_plan_writes_strict_json(capsys):
    """Where the device cannot be used at the posture there are no actuator forces: JSON null, never NaN."""
    rc = main(["plan", "--posture", "shoulder=-51.57,elbow=0", "--hand-force", "0,5,0", "--target", "BIClong=20N",
               "--device", "orthosis4", "--json"])
    assert rc == 3
    out = json.loads(capsys.readouterr().out, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    assert out["status"] == "infeasible" and out["actuators"] is None and out["targets_met"] is False


# -- errors in the command line's terms, pipes, sweep output ---------------------------------
def test_an_angle_outside_the_range_is_said_in_degrees(capsys):
    assert main(["estimate", "--posture", "elbow=200", "--hand-load", "10"]) == 1
    err = capsys.readouterr().err
    assert "--posture: 'r_elbow_flex' at 200° is outside its range of motion [0°, 130°]" in err
    assert "rad" not in err
    assert main(["sweep", "--posture", "elbow=100:200:3", "--hand-load", "19.8", "--target", "BIClong=0.9"]) == 1
    assert "'r_elbow_flex' at 100° to 200° is outside its range of motion [0°, 130°]" in capsys.readouterr().err


def test_a_range_of_motion_error_is_said_in_degrees():
    from pmfc.cli import _range_of_motion_message

    e = pmfc.errors.RangeOfMotionError("elbow", np.radians(150.0), 0.0, np.radians(130.0), time=0.5,
                                       also="r_elbow_flex")
    assert _range_of_motion_message(e) == ("joint elbow (r_elbow_flex) at t = 0.5 s is at 150°, outside its range "
                                           "of motion [0°, 130°]")


def test_target_suggestions_are_in_command_line_syntax(capsys):
    assert main(["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BRA=0.5"]) == 1
    err = capsys.readouterr().err
    assert "--target BRA=50N (a force) or --target BRA=0.1act (an activation)" in err
    assert "pmfc." not in err


def test_check_names_its_own_coordinates_option(capsys):
    assert main(["check", "--model", "upper_limb", "--hand-load", "5", "--target", "BIClong=0.8"]) == 1
    err = capsys.readouterr().err
    assert "--coordinates SHOULDER,ELBOW" in err and "coordinates=" not in err
    parser = build_parser()
    assert parser.parse_args(["check", "--target", "BIClong=0.8", "--coordinates", "a,b"]).coordinates == "a,b"
    assert main(["check", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.8",
                 "--coordinates", "elbow"]) == 2
    assert "expected two coordinates SHOULDER,ELBOW" in capsys.readouterr().err


@pytest.mark.parametrize("reader", ["head -1", "true"])
def test_a_closed_pipe_exits_quietly_with_141(reader):
    import subprocess

    cmd = (f"set -o pipefail; {sys.executable} -m pmfc estimate --model upper_limb --hand-load 10 | {reader}; "
           "echo status=$?")
    run = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert "Traceback" not in run.stderr and "BrokenPipeError" not in run.stderr, run.stderr
    assert run.stderr == ""
    # head -1 may read everything before the pipe closes (status 0); true never reads (141).
    assert run.stdout.strip().splitlines()[-1] in (("status=141",) if reader == "true" else
                                                    ("status=141", "status=0"))


def test_sweep_output_format_by_suffix_and_undefined_points(capsys, tmp_path):
    csv_path = tmp_path / "r.csv"
    argv = ["sweep", "--posture", "elbow=80:100:2", "--hand-load", "19.8", "--target", "BRA=0.5:1:3"]
    assert main([*argv, "-o", str(csv_path)]) == 0
    out = capsys.readouterr().out
    assert "infeasible 0; undecided 0; undefined 6" in out
    assert "undefined (no plan means anything there): 'BRA' carries no force in the nominal state" in out
    assert "--target BRA=50N (a force) or --target BRA=0.1act (an activation)" in out
    assert f"wrote {csv_path} (CSV)" in out
    import csv

    rows = list(csv.DictReader(csv_path.open()))
    assert len(rows) == 6 and {r["status"] for r in rows} == {"undefined"}
    assert [float(r["q_r_elbow_flex_deg"]) for r in rows[::3]] == [80.0, 100.0]
    assert "forces_BIClong" in rows[0] and "gamma_BRA" in rows[0]
    assert not csv_path.read_bytes().startswith(b"CDF")
    assert main([*argv, "-o", str(tmp_path / "r.txt")]) == 2
    err = capsys.readouterr().err
    assert "argument -o/--output" in err and ".nc (netCDF), .zarr (zarr) or .csv" in err
    assert not (tmp_path / "r.txt").exists()


def test_sweep_plot_over_three_dimensions_picks_a_slice(capsys, tmp_path):
    png = tmp_path / "m.png"
    argv = ["sweep", "--posture", "elbow=80:100:3", "--hand-load", "19.8", "--target", "BIClong=0.9:1:3",
            "--target", "TRIlat=0.9:1.1:3", "--plot", str(png)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "argument --plot" in err and "--select NAME=VALUE" in err and "select=" not in err
    assert main([*argv, "--select", "elbow=91"]) == 0
    assert "map at q_r_elbow_flex = 90°" in capsys.readouterr().out
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert main([*argv, "--select", "BIClong=1", "--select", "gamma_BIClong=0.9"]) == 2
    assert "given twice" in capsys.readouterr().err


def test_import_osim_reports_progress_and_leaves_no_opensim_log(shared_models, tmp_path, capsys, monkeypatch):
    pytest.importorskip("opensim", reason="the import needs the 'opensim' package")
    monkeypatch.chdir(tmp_path)
    assert main(["import-osim", str(shared_models / "arm26.osim"), "-o", "arm.json", "--max-degree", "2",
                 "--samples", "50", "--holdout", "20"]) == 0
    captured = capsys.readouterr()
    assert "pmfc import-osim: [" in captured.err and "path fit: muscle BRA (6 of 6)" in captured.err
    assert "held-out fit errors" in captured.out and "random postures not used in the fit" in captured.out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.json"]  # no opensim.log


def test_method_regions_from_the_command_line(capsys, tmp_path):
    # plan: the map's proof and its global optimum, as the library gives them.
    args = ["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.5", "--device",
            "orthosis4", "--method", "regions", "--json"]
    assert main(args) == 3  # the targets are not met
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "infeasible"
    assert out["reasons"][0].startswith("no region of the wearer's response reaches the targets")
    assert main([a if a != "BIClong=0.5" else "BIClong=0.9" for a in args]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "feasible"
    # sweep: the map decides the points; the verdicts are the search's.
    files = {}
    for method in ("regions", "search"):
        files[method] = tmp_path / f"{method}.nc"
        assert main(["sweep", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.8:1.2:5",
                     "--target", "TRIlat=0.8:1.2:5", "--device", "orthosis4", "--method", method,
                     "-o", str(files[method])]) == 0
        assert "undecided 0" in capsys.readouterr().out
    by_map, by_search = pmfc.load_sweep(files["regions"]), pmfc.load_sweep(files["search"])
    assert (by_map.status == by_search.status).all() and (by_map.method == "map").all()
    assert main(["sweep", "--target", "BIClong=0.9", "--method", "map"]) == 2


# -- estimate --motion ---------------------------------------------------------------------
def _read_sto(path):
    """(labels, time, data) of a storage file that write_storage wrote: the header up to endheader, then a table."""
    lines = path.read_text().splitlines()
    end = lines.index("endheader")
    assert lines[:end][1:] == ["version=1", f"nRows={len(lines) - end - 2}",
                               f"nColumns={len(lines[end + 1].split())}", "inDegrees=no"]
    labels = lines[end + 1].split("\t")
    table = np.array([[float(v) for v in row.split("\t")] for row in lines[end + 2:]])
    assert labels[0] == "time"
    return labels[1:], table[:, 0], table[:, 1:]


def _pipeline(path, lowpass=None, physiology=False, min_activation=0.0, hand_force=None):
    """What the CLI should compute: the library's read_motion, inverse dynamics and estimate, all frames at once."""
    from pmfc.io.storage import read_motion

    model = pmfc.load_model("arm26")
    mot = read_motion(path, lowpass=lowpass, coordinates=model)
    tau = model.joint_torques(mot.q, mot.qd, mot.qdd, hand_force=hand_force)
    est = pmfc.estimate(model, mot.q, tau, qd=mot.qd if physiology else None, physiology=physiology,
                        min_activation=min_activation)
    return model, mot, est


@pytest.fixture(scope="module")
def arm26_motion(shared_models):
    path = shared_models.parent / "motions" / "opensim-core-arm26" / "arm26_InverseKinematics.mot"
    if not path.is_file():
        pytest.skip(f"OpenSim's arm26 motion not found at {path}: this test needs the project's ../shared folder "
                    "(set PMFC_SHARED to point elsewhere)")
    return path


@pytest.fixture()
def small_motion(tmp_path):
    """A 41-frame arm26 motion over 1 s in degrees (the elbow swinging 30° to 110°), written as OpenSim reads it."""
    from pmfc.io.storage import write_storage

    t = np.linspace(0.0, 1.0, 41)
    q = np.column_stack([np.full_like(t, 10.0), 70.0 - 40.0 * np.cos(2 * np.pi * t)])
    path = tmp_path / "swing.mot"
    write_storage(path, t, ["r_shoulder_elev", "r_elbow_flex"], q, in_degrees=True)
    return path


def test_estimate_motion_matches_the_library_pipeline(arm26_motion, tmp_path, capsys):
    pytest.importorskip("matplotlib", reason="--plot needs matplotlib (extra 'plot')")
    out, act, png = tmp_path / "out.sto", tmp_path / "act.sto", tmp_path / "forces.png"
    assert main(["estimate", "--model", "arm26", "--motion", str(arm26_motion), "--lowpass", "6", "--physiology",
                 "--min-activation", "0.01", "-o", str(out), "--activations", str(act), "--plot", str(png)]) == 0
    captured = capsys.readouterr()
    model, mot, est = _pipeline(arm26_motion, lowpass=6, physiology=True, min_activation=0.01)
    labels, t, forces = _read_sto(out)
    assert labels == list(model.muscles) and len(t) == 121
    np.testing.assert_array_equal(t, mot.time)  # every number written with the digits that read back
    np.testing.assert_allclose(forces, est.forces, rtol=0, atol=1e-9)
    assert forces.min() >= 0.01 * est.fmax.min() - 1e-9
    labels, t, activations = _read_sto(act)
    np.testing.assert_allclose(activations, est.activations, rtol=0, atol=1e-12)
    assert activations.min() >= 0.01 - 1e-12
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000
    text = captured.out
    assert "121 frames, t = -2e-07 to 0.999999 s" in text and "low-passed at 6 Hz" in text
    assert "activation floor 0.01" in text and "certificate: all 121 frames certified" in text
    assert f"wrote {out} (121 frames, 6 muscle forces [N])" in text and f"wrote {png}" in text
    assert "solver newton" in text
    peak = {line.split()[0]: float(line.split()[1]) for line in text.splitlines() if line.startswith("BIClong ")}
    assert peak["BIClong"] == pytest.approx(est.forces[:, model.muscles.index("BIClong")].max(), abs=1e-3)
    assert captured.err == ""  # no progress bar off a terminal, no warning


def test_estimate_motion_json_csv_and_summary_without_shared_data(small_motion, capsys):
    model, mot, est = _pipeline(small_motion, hand_force=[0.0, -10.0, 0.0])
    argv = ["estimate", "--motion", str(small_motion), "--hand-load", "10"]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["muscles"] == list(model.muscles) and out["time_s"] == mot.time.tolist()
    np.testing.assert_allclose(out["forces_N"], est.forces, rtol=0, atol=1e-9)
    np.testing.assert_allclose(out["tau_Nm"], est.tau, rtol=0, atol=1e-12)
    assert out["certified"] == [True] * 41 and out["all_certified"] and out["solver"] == "newton"
    assert out["hand_force_N"] == [0.0, -10.0, 0.0] and out["lowpass_Hz"] is None and not out["physiology"]
    assert main([*argv, "--csv"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()
    assert rows[0] == "time_s," + ",".join(f"{m}_N" for m in model.muscles) and len(rows) == 42
    np.testing.assert_allclose([float(v) for v in rows[-1].split(",")[1:]], est.forces[-1], rtol=1e-8)
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert f"motion {small_motion}: 41 frames, t = 0 to 1 s" in text
    assert "hand force [0.0, -10.0, 0.0] N (world frame) at every frame" in text
    assert "certificate: all 41 frames certified" in text and "wrote" not in text
    mean = est.forces.mean(axis=0)
    for j, m in enumerate(model.muscles):
        line = next(r for r in text.splitlines() if r.split()[:1] == [m])
        assert float(line.split()[2]) == pytest.approx(mean[j], abs=1e-3)


def test_estimate_motion_in_batches_with_a_progress_bar(small_motion, capsys, monkeypatch):
    """Frames go to pmfc.estimate a batch at a time: the same forces, and a bar on a terminal."""
    import pmfc.cli

    _, _, est = _pipeline(small_motion, physiology=True)
    monkeypatch.setattr(pmfc.cli, "_BATCH_FRAMES", 7)  # 41 frames: 6 batches, so the bar shows at once
    monkeypatch.setattr(pmfc.cli, "_stderr_is_terminal", lambda: True)
    assert main(["estimate", "--motion", str(small_motion), "--physiology", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    np.testing.assert_allclose(out["forces_N"], est.forces, rtol=0, atol=1e-9)
    assert out["solver"] == "newton" and len(out["certified"]) == 41
    assert "pmfc estimate" in captured.err and "frame" in captured.err


@pytest.mark.parametrize("extra, option, fragment", [
    (["--posture", "elbow=90"], "--posture", "not allowed with --motion"),
    (["--torque", "elbow=1"], "--torque", "not allowed with --motion"),
    (["--lowpass", "0"], "--lowpass", "expected a cut-off frequency > 0 [Hz]"),
    (["--lowpass", "nan"], "--lowpass", "expected a finite number"),
    (["--min-activation", "1"], "--min-activation", "expected an activation in [0, 1)"),
    (["--range-tol", "0.5"], "--range-tol", "expected a tolerance in [0, 0.1] rad"),
])
def test_estimate_motion_usage_errors_name_the_option(capsys, tmp_path, extra, option, fragment):
    assert main(["estimate", "--motion", str(tmp_path / "m.mot"), *extra]) == 2
    err = capsys.readouterr().err
    assert f"argument {option}: " in err and fragment in err and "Traceback" not in err


@pytest.mark.parametrize("option", [["-o", "f.sto"], ["--activations", "a.sto"], ["--lowpass", "6"],
                                    ["--range-tol", "0.01"]])
def test_motion_options_need_a_motion(capsys, option):
    assert main(["estimate", "--posture", "elbow=90", *option]) == 2
    assert f"argument {'-o/--output' if option[0] == '-o' else option[0]}: needs --motion FILE.mot" in \
        capsys.readouterr().err


def test_estimate_motion_input_errors_exit_1(capsys, tmp_path, small_motion):
    from pmfc.io.storage import write_storage

    assert main(["estimate", "--motion", str(tmp_path / "absent.mot")]) == 1
    assert capsys.readouterr().err == f"pmfc estimate: error: --motion {tmp_path / 'absent.mot'}: no such file\n"
    t = np.linspace(0.0, 0.5, 11)
    write_storage(tmp_path / "elbow.sto", t, ["r_elbow_flex"], np.full((11, 1), 1.0))
    assert main(["estimate", "--motion", str(tmp_path / "elbow.sto")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("pmfc estimate: error: --motion: coordinate 'r_shoulder_elev' is not a column of")
    assert err.count("\n") == 1
    # a hair outside the elbow's range at frame 3: said in degrees with its time, and --range-tol accepts it
    q = np.column_stack([np.zeros(11), 2.0 * (t - 0.15) ** 2 - 0.001])  # in radians: -0.001 rad at t = 0.15 s
    write_storage(tmp_path / "low.sto", t, ["r_shoulder_elev", "r_elbow_flex"], q)
    assert main(["estimate", "--motion", str(tmp_path / "low.sto")]) == 1
    err = capsys.readouterr().err
    assert "'r_elbow_flex' at frame 3 (t = 0.15 s) is at -0.0572958°, outside its range of motion [0°, 130°]" in err
    assert "--range-tol 0.002 [rad] accepts it" in err and "range_tol=" not in err
    assert main(["estimate", "--motion", str(tmp_path / "low.sto"), "--range-tol", "0.002"]) == 0
    capsys.readouterr()
    # frames the muscles cannot carry: named by frame and time in the whole motion, whatever the batch
    assert main(["estimate", "--motion", str(small_motion), "--hand-load", "300"]) == 1
    err = capsys.readouterr().err
    assert "--motion: the muscles cannot produce the torque of" in err and "short by" in err
    assert "frame 0 (t = 0 s)" in err and err.count("\n") == 1
    # a model without a skeleton has no inverse dynamics
    model = pmfc.Model.from_arrays(np.array([[0.05, 0.01], [0.0, 0.02]]), pcsa=[1e-4, 1e-3],
                                   coordinates=["r_shoulder_elev", "r_elbow_flex"], muscles=["a", "b"])
    model.to_file(tmp_path / "mine.json")
    assert main(["estimate", "--model", str(tmp_path / "mine.json"), "--motion", str(small_motion)]) == 1
    assert "has no skeleton" in capsys.readouterr().err


def test_estimate_help_documents_the_motion_options(capsys):
    assert main(["estimate", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    for fragment in ("--motion FILE.mot", "--lowpass HZ", "--range-tol RAD", "--physiology", "--activations FILE.sto",
                     "OpenSim 4.6 uses 0.01 for Thelen muscles", "-o FILE.sto, --output FILE.sto"):
        assert fragment in out


def test_unwritable_outputs_name_the_file_without_errno(capsys, tmp_path):
    bad = tmp_path / "no" / "such" / "dir" / "fig.png"
    assert main(["plan", "--posture", "elbow=90", "--hand-load", "19.8", "--target", "BIClong=0.8",
                 "--plot", str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"cannot use '{bad}': No such file or directory" in err and "Errno" not in err


def test_import_osim_of_a_file_that_is_not_a_model(capsys, tmp_path):
    pytest.importorskip("opensim", reason="import-osim needs the opensim package (extra 'opensim')")
    text = tmp_path / "notes.osim"
    text.write_text("hello\n")
    assert main(["import-osim", str(text), "-o", str(tmp_path / "m.json")]) == 1
    assert "not an OpenSim model file: it is not XML" in capsys.readouterr().err
    other = tmp_path / "other.osim"
    other.write_text('<?xml version="1.0"?><Storage/>\n')
    assert main(["import-osim", str(other), "-o", str(tmp_path / "m.json")]) == 1
    assert "its root element is <Storage>" in capsys.readouterr().err
