"""Input errors are pmfc errors: each names the argument, file or muscle at fault, and
``except pmfc.errors.PmfcError`` catches it (while it stays a ValueError/TypeError/KeyError)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pmfc
from pmfc.errors import ModelFileError, PmfcError, PmfcTypeError, PmfcValueError, UnknownNameError
from pmfc.io.devicefile import read_device
from pmfc.io.orthosisfile import read_orthosis
from pmfc.planning.targets import TargetError, resolve_targets

A = np.array([[0.03, 0.02], [0.0, 0.01]])
PCSA = [1e-4, 2e-4]


@pytest.fixture(scope="module")
def arm26():
    return pmfc.load_model("arm26")


@pytest.fixture(scope="module")
def orthosis():
    return pmfc.load_orthosis("odemis2018")


def raises(kind, match):
    """``pytest.raises`` of a PmfcError that is also ``kind``."""
    class _Both:
        def __enter__(self):
            self.cm = pytest.raises(kind, match=match)
            self.info = self.cm.__enter__()
            return self.info

        def __exit__(self, *exc):
            out = self.cm.__exit__(*exc)
            if out:  # the exception matched: it must be a pmfc error too
                assert isinstance(self.info.value, PmfcError), type(self.info.value)
            return out
    return _Both()


def test_error_classes():
    assert issubclass(PmfcValueError, PmfcError) and issubclass(PmfcValueError, ValueError)
    assert issubclass(PmfcTypeError, PmfcError) and issubclass(PmfcTypeError, TypeError)
    assert issubclass(pmfc.UnknownMuscleError, KeyError)  # as before
    assert issubclass(ModelFileError, ValueError) and issubclass(TargetError, ValueError)


# -- attaching an orthosis ----------------------------------------------------------------
def test_attach_needs_a_model(orthosis, arm26):
    with raises(TypeError, r"a pmfc.Model, got str 'arm26'.*pmfc.load_model\('arm26'\)"):
        orthosis.attach("arm26")
    with raises(TypeError, "a pmfc.Model, got object"):
        orthosis.attach(object())
    worn = orthosis.attach(arm26)
    with raises(TypeError, r"already attached.*worn.model"):
        orthosis.attach(worn)
    with raises(TypeError, "the string 'ab'"):
        orthosis.attach(arm26, "ab")
    with raises(KeyError, "coordinate names are strings, not int; coordinate number 0 is 'r_shoulder_elev'"):
        orthosis.attach(arm26, [0, 1])
    with raises(ValueError, "max_axis_angle"):
        orthosis.attach(arm26, max_axis_angle=-1.0)
    with raises(ValueError, r"max_axis_angle must be an angle in \[0, pi\]"):
        orthosis.attach(arm26, max_axis_angle=100.0)  # degrees by mistake: every axis would pass
    with raises(TypeError, r"orthosis must be a pmfc.Orthosis.*load_orthosis\('odemis2018'\)"):
        pmfc.AttachedOrthosis("odemis2018", arm26, None)
    with raises(TypeError, r"params must be an OrthosisParams.*load_orthosis"):
        pmfc.Orthosis("odemis2018")
    with raises(TypeError, "model must be a pmfc.Model"):
        worn.torque_set("arm26", [0.0, 1.0])
    with raises(ValueError, "gain"):
        worn.human_torque([0.0, 1.0], gain=[1.0, 2.0, 3.0])
    with raises(ValueError, "must differ"):  # an existing check, now a PmfcError
        orthosis.attach(arm26, ("r_elbow_flex", "r_elbow_flex"))


def test_orthosis_values(orthosis):
    with raises(ValueError, "'shoulder_flexion' is nan"):
        orthosis.check_posture([math.nan, 0.0])
    with raises(ValueError, "gravity must be a finite non-negative"):
        orthosis.with_gravity(-1.0)
    with raises(TypeError, "g must be a number"):
        orthosis.with_gravity("9.81")
    with raises(ValueError, "origin must be 3 finite"):
        pmfc.Orthosis(orthosis.params, origin=[1.0, 2.0])
    with raises(ValueError, "qd has 2 frames but q has 1"):
        pmfc.orthosis.lagrangian_dynamics(orthosis, [0.0, 0.0], np.zeros((2, 2)))
    with raises(TypeError, "takes a file path"):
        pmfc.Orthosis.from_file(3)


# -- targets --------------------------------------------------------------------------------
@pytest.mark.parametrize("make, value, match", [
    (pmfc.Force, "abc", r"pmfc.Force\(newtons\) must be a force \[N\].*got str 'abc'"),
    (pmfc.Force, -1.0, r"pmfc.Force\(newtons\).*>= 0.*got -1"),
    (pmfc.Force, math.nan, r"pmfc.Force\(newtons\).*got nan"),
    (pmfc.Force, math.inf, r"pmfc.Force\(newtons\).*got inf"),
    (pmfc.Force, None, r"pmfc.Force\(newtons\).*got NoneType"),
    (pmfc.Force, True, r"pmfc.Force\(newtons\).*got True"),
    (pmfc.Force, [], "empty array"),
    (pmfc.Force, [[1.0]], r"shape \(1, 1\)"),
    (pmfc.Force, [1.0, -2.0], "got -2"),
    (pmfc.Activation, -0.1, r"pmfc.Activation\(value\).*got -0.1"),
    (pmfc.Activation, "0.2", r"pmfc.Activation\(value\).*got str '0.2'"),
    (pmfc.Ratio, -0.5, r"pmfc.Ratio\(gamma\).*got -0.5"),
    (pmfc.Ratio, "x", r"pmfc.Ratio\(gamma\).*got str 'x'"),
])
def test_target_values(make, value, match):
    with raises(ValueError, match):
        make(value)


def test_target_values_that_stay_valid():
    assert pmfc.Force(0).newtons == 0
    assert pmfc.Activation(2.0).value == 2.0  # beyond capacity: an infeasible target, not an input error
    assert list(pmfc.Force(np.array([300.0, 360.0])).newtons) == [300.0, 360.0]  # a sweep's grid
    assert pmfc.Ratio(np.float64(0.5)).gamma == 0.5


def test_target_keys_and_grids_in_a_plan(arm26):
    q = np.array([0.0, 1.5])
    tau = arm26.joint_torques(q, hand_force=(0, -20, 0))
    with raises(KeyError, "unknown muscle 0 .*muscle names are strings, not int; muscle number 0 is 'TRIlong'"):
        pmfc.plan(arm26, q, tau, {0: 0.5})
    with raises(KeyError, "unknown muscle None"):
        resolve_targets({None: 0.5}, arm26.muscles, np.ones(6), arm26.fmax)
    with raises(ValueError, r"target of 'BRA' is Force.*2 values; a plan takes one value per muscle"):
        pmfc.plan(arm26, q, tau, {"BRA": pmfc.Force([1.0, 2.0])})
    with raises(ValueError, "target ratio of 'BRA' must be a finite number >= 0, got nan"):
        pmfc.plan(arm26, q, tau, {"BRA": math.nan})
    with raises(KeyError, "unknown muscle 0"):
        arm26.muscle_index(0)
    with raises(KeyError, "unknown muscle"):
        arm26.muscle_index(["BRA"])  # unhashable


# -- models from arrays ---------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, kind, match", [
    (dict(muscles=[1, 2]), TypeError, r"muscles\[0\] must be a muscle name \(a string\), got int 1"),
    (dict(coordinates=["a", 2]), TypeError, r"coordinates\[1\] must be a coordinate name.*got int 2"),
    (dict(muscles="ab"), TypeError, "muscles must be a sequence of muscle names.*got str 'ab'"),
    (dict(muscles=3), TypeError, "muscles must be a sequence"),
    (dict(muscles=["a", "a"]), ValueError, r"duplicate muscle names in muscles: \['a'\]"),
    (dict(coordinates=["q", "q"]), ValueError, r"duplicate coordinate names in coordinates: \['q'\]"),
    (dict(muscles=["a", ""]), ValueError, r"muscles\[1\] is an empty muscle name"),
    (dict(pcsa=[1e-4, "x"]), ValueError, "pcsa must be 2 positive finite areas"),
    (dict(pcsa=[1e-4, -1.0]), ValueError, "pcsa must be 2 positive finite areas"),
    (dict(fmax=[1.0, 2.0, 3.0]), ValueError, "fmax must be 2 positive finite forces"),
    (dict(specific_tension="x"), TypeError, "specific_tension must be a positive number"),
    (dict(specific_tension=-1.0), ValueError, "specific_tension must be a positive number"),
])
def test_from_arrays_bad_arguments(kwargs, kind, match):
    args = dict(pcsa=PCSA) | kwargs
    with raises(kind, match):
        pmfc.Model.from_arrays(A, **args)


@pytest.mark.parametrize("kwargs, kind, match", [
    (dict(muscles=["a", "a"]), ValueError, r"duplicate muscle names in muscles: \['a'\]"),
    (dict(muscles=["a", ""]), ValueError, r"muscles\[1\] is an empty muscle name"),
    (dict(coordinates=["q", "q"]), ValueError, r"duplicate coordinate names in coordinates"),
    (dict(muscles="ab"), TypeError, "muscles must be a sequence of muscle names"),
])
def test_estimate_from_arrays_checks_its_names(kwargs, kind, match):
    """Names given twice or blank would make the estimate's ``force(name)`` ambiguous."""
    args = dict(pcsa=PCSA) | kwargs
    with raises(kind, match):
        pmfc.estimate_from_arrays(A, np.zeros(np.shape(A)[0]), **args)


@pytest.mark.parametrize("arms, match", [
    (np.zeros((2, 0)), r"at least one coordinate \(row\) and one muscle \(column\), got shape \(2, 0\)"),
    (np.zeros((0, 2)), r"at least one coordinate.*got shape \(0, 2\)"),
    ([], r"moment_arms must have shape \(M, N\).*got \(0,\)"),
    ([[math.nan, 0.01], [0.0, 0.01]], "moment_arms must be finite; the entry of coordinate 'q0' and muscle 'm0'"),
    ([[0.01, 0.02], [0.01]], "moment_arms must be .*its rows have different lengths"),
    ([["a", "b"]], "moment_arms must be a 2-D array of numbers"),
])
def test_from_arrays_bad_moment_arms(arms, match):
    with raises(ValueError, match):
        pmfc.Model.from_arrays(arms, pcsa=PCSA)


def test_moment_arms_of_the_wrong_type():
    with raises(TypeError, "moment_arms must be a 2-D array of numbers.*got the string 'abc'"):
        pmfc.Model.from_arrays("abc", pcsa=PCSA)


def test_model_constructor_checks():
    paths = pmfc.paths.ConstantMomentArms([[0.01]])
    with raises(ValueError, "ranges must have shape"):
        pmfc.Model("x", ["a"], ["m"], [1e-4], paths, ranges=[[math.nan, 1.0]])
    with raises(ValueError, "gravity must be 3 finite numbers"):
        pmfc.Model("x", ["a"], ["m"], [1e-4], paths, gravity=[0.0, -9.81])
    with raises(ValueError, "default_posture must have shape"):
        pmfc.Model("x", ["a"], ["m"], [1e-4], paths, default_posture=[0.0, 0.0])
    with raises(ValueError, "at least one coordinate and one muscle"):
        pmfc.Model("x", ["a"], [], [], pmfc.paths.ConstantMomentArms(np.zeros((1, 0))))
    with raises(ValueError, "moment_arms must be a finite array"):
        pmfc.paths.ConstantMomentArms([0.01, 0.02])


# -- postures -------------------------------------------------------------------------------
def test_postures(arm26):
    with raises(ValueError, r"q must have shape \(2,\) or \(T, 2\), got \(0,\)"):
        arm26.check_posture([])
    with raises(ValueError, r"q is an empty batch, shape \(0, 2\); give at least one posture"):
        arm26.check_posture(np.zeros((0, 2)))
    with raises(ValueError, "q must be an array of numbers, got str"):
        arm26.check_posture("ab")
    with raises(ValueError, "'r_elbow_flex' is nan"):
        arm26.moment_arms([0.0, math.nan])
    with raises(ValueError, "coordinate 'r_shoulder_elev' is 10 rad"):
        arm26.check_posture([10.0, 0.0])
    with raises(ValueError, "qd"):
        arm26.joint_torques([0.0, 1.0], qd=[1.0, 2.0, 3.0])
    with raises(ValueError, "q is an empty batch"):
        pmfc.estimate(arm26, np.zeros((0, 2)), np.zeros(2))


def test_reduce_arguments(arm26):
    with raises(TypeError, r"free must be a sequence.*free=\['r_elbow_flex'\]"):
        arm26.reduce("r_elbow_flex")
    with raises(ValueError, "at least one free coordinate"):
        arm26.reduce([])
    with raises(TypeError, r"fixed\['r_shoulder_elev'\] must be an angle"):
        arm26.reduce(["r_elbow_flex"], {"r_shoulder_elev": "0"})
    with raises(TypeError, "fixed must be a mapping"):
        arm26.reduce(["r_elbow_flex"], [0.0])


# -- the response map ----------------------------------------------------------------------
def test_response(arm26):
    q = np.array([0.0, 1.0])
    with raises(ValueError, r"eta must have shape \(2,\) or \(T, 2\), got \(3,\)"):
        pmfc.response(arm26, q, [1.0, 2.0, 3.0])
    with raises(ValueError, "eta must be finite; 'r_shoulder_elev' is nan"):
        pmfc.response(arm26, q, [math.nan, 1.0])
    with raises(ValueError, "q must be finite; 'r_shoulder_elev' is nan"):
        pmfc.response(arm26, [math.nan, 1.0], [1.0, 1.0])
    with raises(ValueError, "eta has 2 frames but q has 3"):
        pmfc.response(arm26, np.zeros((3, 2)), np.zeros((2, 2)))
    with raises(TypeError, r"model must be a pmfc.Model, got str 'arm26'.*load_model"):
        pmfc.response("arm26", q, [1.0, 1.0])
    with raises(ValueError, "exponent must be a finite number r > 1, got 1"):
        pmfc.response(arm26, q, [1.0, 1.0], exponent=1)
    with raises(TypeError, "exponent must be a number"):
        pmfc.response(arm26, q, [1.0, 1.0], exponent="2")
    with raises(ValueError, "pcsa must be 3 positive areas"):
        pmfc.response_forces(np.ones((2, 3)), [1.0, 1.0], pcsa=[1.0, 1.0], fmax=[1.0, 1.0])
    with raises(ValueError, r"eta must have shape \(2,\)"):
        pmfc.response_forces(np.ones((2, 3)), [1.0], pcsa=[1.0] * 3, fmax=[1.0] * 3)
    f = pmfc.response_forces(np.ones((2, 3)), [1.0, 1.0], pcsa=[1.0] * 3, fmax=[np.inf] * 3)
    np.testing.assert_allclose(f, 2.0)


# -- files ----------------------------------------------------------------------------------
READERS = {
    "model": pmfc.Model.from_file,
    "device": read_device,
    "orthosis": read_orthosis,
    "orthosis_method": pmfc.Orthosis.from_file,
}


@pytest.fixture
def files(tmp_path):
    (tmp_path / "bad.json").write_bytes(b'{"format": "pmfc-model", "name": "\xff\xfe"}')
    (tmp_path / "empty.json").write_bytes(b"")
    (tmp_path / "blank.json").write_text("  \n")
    (tmp_path / "text.json").write_text("hello")
    return tmp_path


@pytest.mark.parametrize("reader", list(READERS))
@pytest.mark.parametrize("name, match", [
    (".", "is a directory, not a file"),
    ("bad.json", r"is not UTF-8 text \(byte 0xff at offset 34\)"),
    ("empty.json", "the file is empty"),
    ("blank.json", "the file is empty"),
    ("text.json", "not valid JSON"),
    ("missing.json", "no such file"),
])
def test_unreadable_files(files, reader, name, match):
    path = files / name
    with raises(ValueError, match) as info:
        READERS[reader](path)
    assert isinstance(info.value, ModelFileError)
    assert info.value.path == str(path) and info.value.field == "<file>"
    with raises(ValueError, match):  # a str path too
        READERS[reader](str(path))


def test_bundled_names_are_not_paths(tmp_path):
    for load, kind, reader in ((pmfc.load_model, "model", "pmfc.Model.from_file"),
                               (pmfc.load_device, "device", "pmfc.io.devicefile.read_device"),
                               (pmfc.load_orthosis, "orthosis", "pmfc.io.orthosisfile.read_orthosis")):
        with raises(KeyError, rf"unknown {kind} .*looks like a path.*use {reader}") as info:
            load(str(tmp_path))
        assert isinstance(info.value, UnknownNameError)
        with raises(TypeError, f"use {reader}"):
            load(tmp_path)
        with raises(TypeError, f"a bundled {kind} is named by a string"):
            load(3)
    with raises(KeyError, "known orthoses: alitokhi4, odemis2018"):
        pmfc.load_orthosis("zzz")
    with raises(TypeError, "Model.from_file takes a file path"):
        pmfc.Model.from_file(3)


def test_every_case_is_caught_by_pmfc_error(arm26, orthosis):
    for call in (lambda: orthosis.attach("arm26"), lambda: pmfc.Force("abc"),
                 lambda: pmfc.Model.from_arrays(A, pcsa=PCSA, muscles=[1, 2]),
                 lambda: arm26.check_posture(np.zeros((0, 2))), lambda: pmfc.load_model("/some/dir"),
                 lambda: pmfc.Model.from_file("/"), lambda: pmfc.response(arm26, [0.0, 1.0], [math.nan, 0.0])):
        with pytest.raises(PmfcError):
            call()


def test_the_library_raises_no_plain_value_or_type_error():
    """Every input error pmfc raises is a PmfcError: no bare ValueError/TypeError with a message in the package.

    The command line's own parsing (caught and reported by ``pmfc.cli.main``) and HiGHS's refusal of a
    model pmfc built itself (an internal error, not an input) are the two exceptions.
    """
    import pathlib
    import re

    allowed = {"cli.py", "solvers/highs.py"}
    root = pathlib.Path(pmfc.__file__).parent
    found = []
    for path in root.rglob("*.py"):
        rel = path.relative_to(root).as_posix()
        if rel in allowed:
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"raise (ValueError|TypeError)\(", line):
                found.append(f"{rel}:{n}: {line.strip()}")
    assert not found, "\n".join(found)


def test_probe_findings_are_pmfc_errors(tmp_path):
    """Inputs a probe found raising numpy's or Python's own errors; each is now a pmfc error naming it."""
    import numpy as np

    import pmfc
    from pmfc.errors import InfeasibleTorqueError, PmfcTypeError, PmfcValueError
    from pmfc.io.opensim import read_motion, write_storage

    m = pmfc.load_model("arm26")
    with pytest.raises(PmfcValueError, match="moment_arms must have at least one frame"):
        pmfc.estimate_from_arrays(np.zeros((2, 0)), [0.0, 0.0], pcsa=[])
    with pytest.raises(PmfcValueError, match="moment_arms must have at least one frame"):
        pmfc.estimate_from_arrays(np.zeros((0, 6)), [], pcsa=m.pcsa)
    for bad in (None, 5):
        with pytest.raises(PmfcTypeError, match="free must be a sequence"):
            m.reduce(free=bad)
    with pytest.raises(PmfcTypeError, match="loads must be"):
        pmfc.sweep(m, postures=np.zeros(2), targets={"BIClong": [0.9]}, loads="a")
    with pytest.raises(PmfcValueError, match="loads must be finite weights .* entry 0"):
        pmfc.sweep(m, postures=np.zeros(2), targets={"BIClong": [0.9]}, loads=[np.nan])
    with pytest.raises(PmfcTypeError, match="moment_arms must be a"):
        pmfc.LinearDevice("a", [0, 0], [1, 1])
    with pytest.raises(PmfcTypeError, match="path must be a file path"):
        read_motion(None)
    with pytest.raises(PmfcTypeError, match="path must be a file path"):
        write_storage(None, [0.0], ["a"], [[1.0]])
    with pytest.raises(PmfcValueError, match="cannot write"):
        write_storage(tmp_path / "missing" / "x.sto", [0.0], ["a"], [[1.0]])
    with pytest.raises(PmfcValueError, match="cannot write"):
        write_storage(tmp_path, [0.0], ["a"], [[1.0]])
    # a shortfall is never negative: the other way round it says "over"
    with pytest.raises(InfeasibleTorqueError) as err:
        pmfc.estimate(m, np.zeros(2), [1e9, 0.0])
    assert "short by -" not in str(err.value)


def test_transposed_moment_arms_are_named_as_such():
    At = np.array([[0.02, -0.02, 0.01], [0.0, 0.03, -0.03]]).T  # 3 muscles as rows: transposed
    with raises(ValueError, r"is moment_arms transposed\? \(its rows are coordinates; or give moment_arms of shape "
                            r"\(2, 3\)\)"):
        pmfc.estimate_from_arrays(At, [1.0, 1.0, 1.0], pcsa=[1e-4] * 3)
    with raises(ValueError, "is moment_arms transposed"):
        pmfc.Model.from_arrays(At, pcsa=[1e-4] * 3)


def test_a_nontarget_weight_on_a_target_is_refused(arm26):
    q = np.radians([20.0, 90.0])
    tau = arm26.joint_torques(q, hand_force=(0.0, -9.8, 0.0))
    with raises(ValueError, r"nontarget weighs \['BIClong'\], which are targets"):
        pmfc.plan(arm26, q, tau, {"BIClong": 0.8}, nontarget={"BIClong": 5.0})
    assert pmfc.plan(arm26, q, tau, {"BIClong": 0.8}, nontarget={"BRA": 5.0}).feasible


def test_write_storage_time_order_message_reads_plainly(tmp_path):
    from pmfc.io.storage import write_storage

    with raises(ValueError, r"t\[2\] = 0.1 does not come after t\[1\] = 0.2$"):
        write_storage(tmp_path / "a.sto", np.array([0.0, 0.2, 0.1]), ["a", "b"], np.zeros((3, 2)))
