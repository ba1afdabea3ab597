"""Read OpenSim motion files (``.mot``, ``.sto``) and write storage files that OpenSim reads.

:func:`read_motion` reads a coordinates file into a :class:`Motion`: the time, the
angles ``q`` [rad] and their rates ``qd`` [rad/s] and ``qdd`` [rad/s²], obtained the
way OpenSim's AnalyzeTool obtains them for its analyses (InverseDynamics,
StaticOptimization) from its ``coordinates_file``, with or without its
``lowpass_cutoff_frequency_for_coordinates``. :func:`write_storage` writes a
version-1 ``.sto`` file that ``opensim.Storage``, ``opensim.TimeSeriesTable`` and the
OpenSim GUI read back.

What OpenSim does to a coordinates file (OpenSim 4.6; ``AnalyzeTool::loadStatesFromFile``,
``SimbodyEngine::formCompleteStorages``, the InverseDynamics and StaticOptimization
analyses), and so what :func:`read_motion` does:

1. With a cut-off frequency ``fc`` [Hz] (``Storage::pad``, ``Storage::lowpassIIR``,
   ``Signal::Pad``, ``Signal::LowpassIIR``):

   a. *pad*: ``N // 2`` rows are put before and after the ``N`` rows, every column,
      time included, reflected through its end point (``2 x[0] - x[k]`` for
      ``k = N//2, ..., 1`` before, ``2 x[N-1] - x[N-1-k]`` for ``k = 1, ..., N//2``
      after), which keeps the value and the slope at both ends;
   b. *resample*, only where the padded times are not uniform (their mean step exceeds
      the smallest one by more than the machine epsilon; a file whose times are
      printed to a few decimals is not uniform): every column is interpolated with a
      natural quintic spline (below) at ``t0, t0 + dt, t0 + 2 dt, ...`` (the sum
      accumulated, up to the last padded time), ``dt`` the smallest step;
   c. *filter*: a third-order Butterworth low-pass (bilinear transform with
      pre-warping, the coefficients of ``scipy.signal.butter(3, 2 fc dt)``) is run
      forward and then backward over each column, each pass starting from the first
      three samples as they are: zero phase, sixth order in all, the gain is 1/2
      (not 1/√2) at ``fc``. A cut-off at or above half the sampling rate is lowered
      to 0.49 of the sampling rate (with a warning, as OpenSim).

   The padded rows are not removed: the splines below span them.
2. The selected columns in degrees are converted to radians (``q``: the samples
   themselves).
3. ``qd``: the first derivative, at the samples, of the natural quintic spline that
   interpolates ``q`` (``GCVSplineSet(5, ...)``, with its default error variance 0,
   which GCVSPL turns into an interpolating spline).
4. ``qdd``: the first derivative, at the samples, of the natural quintic spline that
   interpolates ``qd`` (the analyses' ``GCVSplineSet(5, states)`` over the speed
   states) -- not the second derivative of the spline of ``q``, which OpenSim's
   InverseDynamicsTool takes instead (on arm26's motion filtered at 6 Hz the two differ
   by 3e-5 rad/s² at most; on unfiltered, noisy angles by far more).
5. The rows kept are those of OpenSim's output: from the last one at or before the
   file's first time to the last one at or before its last time. After a resampling
   these are on the resampled grid, which may be shifted from the file's times by a
   fraction of a step (arm26's ``-2e-7 s, 0.00833313 s, ...`` for
   ``0, 0.00833333, ...``).

OpenSim also assembles every frame (``Model::assemble``), which changes nothing in a
model without constraints; the coordinates a constraint makes dependent are not
corrected here.

The *natural quintic spline* through ``(t_k, y_k)`` is the spline of degree 5 with
knots at the ``t_k`` whose third and fourth derivatives vanish at both ends (the
minimiser of the integral of the squared third derivative among the interpolants).
OpenSim's GCVSPL, asked for an error variance of 0, lowers its smoothing parameter
until it reaches its floor (1e-15, normalised) rather than 0, and leaves a relative
residual of about 1e-13 at the knots; pmfc interpolates exactly, so values and
derivatives agree with OpenSim's to about that order, not to the bit.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.signal import lfilter, lfiltic

from .._common import readonly, real
from ..errors import ModelFileError, PmfcTypeError, PmfcValueError, close_names
from ._json import read_file_bytes

__all__ = ["Motion", "read_motion", "write_storage"]

#: OpenSim's degrees-to-radians factor (SimTK_DEGREE_TO_RADIAN as a double).
_DEG = math.pi / 180.0
#: SimTK::Eps, the machine epsilon: OpenSim resamples when the mean step exceeds the smallest by more.
_EPS = float(np.finfo(float).eps)
#: Storage::MAX_RESAMPLE_SIZE: OpenSim never resamples to more steps than this.
_MAX_RESAMPLE = 100_000
#: Fewest frames a quintic spline needs (GCVSPL: 2 * half-order).
_MIN_FRAMES = 6


@dataclass(frozen=True)
class Motion:
    """A motion: coordinate angles over time, with their first and second time derivatives.

    Attributes
    ----------
    time : ndarray, shape (T,)
        Time of each frame [s], strictly increasing.
    coordinates : tuple of str
        The coordinates (the file's column labels), in the order of the columns of
        ``q``, ``qd`` and ``qdd``.
    q : ndarray, shape (T, M)
        Coordinate values [rad for rotational coordinates; a translation keeps the
        file's unit].
    qd : ndarray, shape (T, M)
        Their time derivatives [rad/s].
    qdd : ndarray, shape (T, M)
        Their second time derivatives [rad/s²].
    source : str
        The file read (``""`` for a motion made in memory).
    lowpass : float or None
        The low-pass cut-off frequency applied [Hz], ``None`` for none.

    The arrays are read-only copies.
    """

    time: np.ndarray
    coordinates: tuple[str, ...]
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    source: str = ""
    lowpass: float | None = None

    def __post_init__(self) -> None:
        coords = _names(self.coordinates, "coordinates")
        object.__setattr__(self, "coordinates", coords)
        time = _float_array(self.time, "time")
        if time.ndim != 1:
            raise PmfcValueError(f"time must have shape (T,), got {time.shape}")
        object.__setattr__(self, "time", time)
        shape = (time.shape[0], len(coords))
        for field in ("q", "qd", "qdd"):
            a = _float_array(getattr(self, field), field)
            if a.shape != shape:
                raise PmfcValueError(f"{field} must have shape (T, M) = {shape} (T frames of time, "
                                     f"M coordinates), got {a.shape}")
            object.__setattr__(self, field, a)
        if not isinstance(self.source, str):
            raise PmfcTypeError(f"source must be a str (a path), got {type(self.source).__name__}")
        if self.lowpass is not None:
            object.__setattr__(self, "lowpass", real(self.lowpass, "lowpass", "a frequency [Hz] or None"))

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def __repr__(self) -> str:
        n = len(self)
        span = f", t = {self.time[0]:.6g} to {self.time[-1]:.6g} s" if n else ""
        shown = ", ".join(repr(c) for c in self.coordinates[:4])
        if len(self.coordinates) > 4:
            shown += f", ... ({len(self.coordinates)} in all)"
        lp = "none" if self.lowpass is None else f"{self.lowpass:g} Hz"
        src = f", source={Path(self.source).name!r}" if self.source else ""
        return f"Motion({n} frames{span}, coordinates=({shown}), lowpass={lp}{src})"


# --------------------------------------------------------------------------- reading


def read_motion(path: str | Path, *, lowpass: float | None = None, coordinates: Any = None) -> Motion:
    """Read an OpenSim coordinates file (``.mot`` or ``.sto``) into a :class:`Motion`.

    The speeds and accelerations are those OpenSim's AnalyzeTool gives its analyses
    (InverseDynamics, StaticOptimization) for the same ``coordinates_file`` and
    ``lowpass_cutoff_frequency_for_coordinates``; the module's documentation
    (:mod:`pmfc.io.storage`) says how. Without ``lowpass`` the angles are the file's
    own; with it they are filtered.

    Headers: OpenSim's version-1 header (``version=1``, ``nRows``, ``nColumns``,
    ``inDegrees``, ..., ``endheader``), the older one without a version (with or
    without a SIMM block: ``name``, ``datacolumns``, ``datarows``, ``range``, ...),
    and the version-2 and later ones of ``TimeSeriesTable`` files of numbers. The
    first column must be ``time``. Angles are in degrees where the header says
    ``inDegrees=yes`` (or ``y``, any case) or, in a header without a version,
    ``Angles are in degrees.``; without either they are in radians, except in a
    ``.mot`` file without a version, which OpenSim takes to be in degrees (a SIMM
    motion). An explicit ``inDegrees=no`` is taken at its word even there (where
    OpenSim 4.6 still assumes degrees).

    Parameters
    ----------
    path : str or Path
        The file.
    lowpass : float, optional
        Low-pass cut-off frequency [Hz] (OpenSim's
        ``lowpass_cutoff_frequency_for_coordinates``); ``None`` (the default): no
        filtering.
    coordinates : sequence of str, or an object with a ``coordinates`` attribute, optional
        The columns to read, in this order: names of columns, or a model (a
        :class:`pmfc.Model`), whose coordinates are taken in its order. ``None``
        (the default): every column after ``time``. In a file in degrees every
        selected column is converted to radians: select rotational coordinates only
        (a pmfc model's coordinates are all rotational), not translations or marker
        positions.

    Returns
    -------
    Motion
        ``q`` [rad], ``qd`` [rad/s], ``qdd`` [rad/s²] of the selected coordinates,
        with the file as ``source`` and the cut-off applied as ``lowpass``.

    Raises
    ------
    ModelFileError
        (a ``ValueError``) naming the file: it is missing, unreadable or malformed
        (no ``endheader``, no ``time`` column, a row count or a value that does not
        parse, times that do not increase strictly, NaN or inf in a selected column),
        or it has fewer than 6 frames (a quintic spline needs 6).
    PmfcValueError
        A name in ``coordinates`` that is not a column of the file (the message
        suggests close ones), a name given twice, no names, or a ``lowpass`` that is
        not positive and finite.
    PmfcTypeError
        ``coordinates`` or ``lowpass`` of the wrong type.

    Warns
    -----
    UserWarning
        When ``lowpass`` is at or above half the sampling rate (it is then lowered to
        0.49 of the sampling rate, as OpenSim does).
    """
    fc: float | None = None
    if lowpass is not None:
        fc = real(lowpass, "lowpass", "a cut-off frequency [Hz] (a real number) or None")
        if not (math.isfinite(fc) and fc > 0):
            raise PmfcValueError(f"lowpass must be a positive, finite cut-off frequency [Hz], got {fc!r} "
                                 "(use None for no filtering)")
    table = _read_table(path)
    where = str(path)
    names = _select(coordinates, table.labels, where)
    idx = [table.labels.index(n) for n in names]
    y = table.data[:, idx]
    bad = ~np.isfinite(y)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ModelFileError(where, names[c], f"row {r + 1} of the data (t = {table.time[r]:.9g} s) is {y[r, c]}")
    t = table.time
    if t.shape[0] < _MIN_FRAMES:
        raise ModelFileError(where, "<data>", f"has {t.shape[0]} frame(s); speeds and accelerations from a "
                             f"quintic spline need at least {_MIN_FRAMES}")
    t_out, q, qd, qdd, fc_used = _opensim_kinematics(t, y, table.in_degrees, fc)
    return Motion(t_out, names, q, qd, qdd, source=where, lowpass=fc_used)


@dataclass(frozen=True)
class _Table:
    labels: list[str]  # data column labels (time excluded)
    time: np.ndarray
    data: np.ndarray  # (T, len(labels))
    in_degrees: bool
    name: str


def _read_text(path: str | Path) -> str:
    """The text of ``path``; a file that cannot be read raises ModelFileError naming it."""
    if not isinstance(path, (str, Path)):
        raise PmfcTypeError(f"path must be a file path (str or pathlib.Path), got {type(path).__name__}")
    raw = read_file_bytes(path)
    if b"\0" in raw[:4096]:
        raise ModelFileError(str(path), "<file>", "is a binary file, not an OpenSim motion or storage file (text)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _header_int(where: str, key: str, rest: str) -> int:
    try:
        return int(rest.split()[0])
    except (ValueError, IndexError):
        raise ModelFileError(where, key, f"expected a whole number, got {rest!r:.40}") from None


def _read_table(path: str | Path) -> _Table:
    """Parse a ``.mot``/``.sto`` file as OpenSim's Storage does (header keys, labels, rows)."""
    where = str(path)
    lines = _read_text(path).splitlines()
    name, version, n_rows, n_cols = "", 0, 0, 0
    degrees: bool | None = None
    angles: bool | None = None  # "Angles are in degrees." of a header without a version
    first, end = True, None
    for k, raw in enumerate(lines):
        line = raw.strip()
        if not line:
            continue
        cut = next((i for i, ch in enumerate(line) if ch in " \t="), len(line))
        key, rest = line[:cut], line[cut:].lstrip(" \t=")
        if key == "endheader":
            end = k
            break
        if key == "name":
            name = rest
        elif key in ("nr", "nRows", "datarows"):
            n_rows = _header_int(where, key, rest)
        elif key in ("nc", "nColumns", "datacolumns"):
            n_cols = _header_int(where, key, rest)
        elif key == "version":
            version = _header_int(where, key, rest)
        elif key == "inDegrees":
            degrees = rest.strip().lower() in ("yes", "y")
        elif key == "Angles" and version == 0:
            if line == "Angles are in degrees.":
                angles = True
            elif line == "Angles are in radians.":
                angles = False
        elif key == "DataType" and rest.strip() != "double":
            raise ModelFileError(where, "DataType", f"only tables of numbers (DataType=double) are read, got {rest!r}")
        elif first:
            name = line
        first = False
    if end is None:
        raise ModelFileError(where, "<header>", "no 'endheader' line: not an OpenSim motion or storage file")
    # OpenSim: inDegrees=yes/no if given (a header without a version may say "Angles are in ...");
    # a .mot file without a version is a SIMM motion, in degrees; radians otherwise.
    is_mot = Path(where).suffix.lower() == ".mot"
    if degrees is None:
        degrees = angles if angles is not None else (version < 1 and is_mot)
    rest_lines = iter(enumerate(lines[end + 1:], start=end + 2))
    labels: list[str] = []
    label_line = 0
    for lineno, raw in rest_lines:
        if raw.strip():
            labels, label_line = raw.split(), lineno
            break
    if not labels:
        raise ModelFileError(where, "<column labels>", "no column labels after 'endheader' (and no data)")
    if labels[0].lower() != "time":
        raise ModelFileError(where, "<column labels>", f"the first column must be 'time', got {labels[0]!r} "
                             f"(line {label_line})")
    if n_cols and n_cols != len(labels):
        raise ModelFileError(where, "nColumns", f"the header says {n_cols} columns but line {label_line} "
                             f"labels {len(labels)}")
    tokens = " ".join(raw for _, raw in rest_lines).split()
    nc = len(labels)
    try:
        values = np.array(tokens, dtype=float)
    except ValueError:
        k = next(i for i, s in enumerate(tokens) if not _is_number(s))
        raise ModelFileError(where, labels[k % nc], f"row {k // nc + 1} of the data: {tokens[k]!r:.40} is not "
                             "a number") from None
    if values.size % nc:
        raise ModelFileError(where, "<data>", f"{values.size} values do not make whole rows of {nc} columns")
    rows = values.size // nc
    if n_rows and rows != n_rows:
        raise ModelFileError(where, "nRows", f"the header says {n_rows} rows but the file has {rows} rows "
                             f"of {nc} columns")
    if rows == 0:
        raise ModelFileError(where, "<data>", "has no rows of data")
    table = values.reshape(rows, nc)
    time = table[:, 0]
    if not np.isfinite(time).all():
        r = int(np.argmin(np.isfinite(time)))
        raise ModelFileError(where, "time", f"row {r + 1} has time {time[r]}")
    steps = np.diff(time)
    if (steps <= 0).any():
        r = int(np.argmax(steps <= 0)) + 1
        raise ModelFileError(where, "time", f"must increase strictly; row {r + 1} (t = {time[r]:.9g} s) does not "
                             f"come after row {r} (t = {time[r - 1]:.9g} s)")
    dup = sorted({s for s in labels[1:] if labels[1:].count(s) > 1})
    if dup:
        raise ModelFileError(where, "<column labels>", f"columns labelled twice: {dup}")
    return _Table(labels[1:], time, table[:, 1:], bool(degrees), name)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _select(coordinates: Any, labels: list[str], where: str) -> tuple[str, ...]:
    """The names of the columns to read, checked against the file's ``labels``."""
    if coordinates is None:
        if not labels:
            raise ModelFileError(where, "<column labels>", "has no columns after 'time'")
        return tuple(labels)
    if not isinstance(coordinates, (str, bytes)) and hasattr(coordinates, "coordinates"):
        names = _names(coordinates.coordinates, "coordinates.coordinates")
    else:
        names = _names(coordinates, "coordinates")
    if not names:
        raise PmfcValueError("coordinates names no column; give None to read them all")
    for n in names:
        if n not in labels:
            near = close_names(n, labels)
            hint = (f"; did you mean {', '.join(repr(s) for s in near)}?" if near else
                    f"; its columns: {', '.join(labels[:12])}" + (" ..." if len(labels) > 12 else ""))
            raise PmfcValueError(f"coordinate {n!r} is not a column of {where}{hint}")
    return names


def _names(names: Any, argument: str) -> tuple[str, ...]:
    """``names`` as a tuple of distinct, non-empty strings, or an error naming ``argument``."""
    if isinstance(names, (str, bytes)):
        raise PmfcTypeError(f"{argument} must be a sequence of names, got the string {names!r:.60} "
                            f"(for one name, give [{names!r:.60}])")
    try:
        out = tuple(names)
    except TypeError:
        raise PmfcTypeError(f"{argument} must be a sequence of names (strings), got "
                            f"{type(names).__name__}") from None
    for k, n in enumerate(out):
        if not isinstance(n, str):
            raise PmfcTypeError(f"{argument}[{k}] must be a name (a string), got {type(n).__name__} {n!r:.60}")
        if not n:
            raise PmfcValueError(f"{argument}[{k}] is an empty name")
    dup = sorted({n for n in out if out.count(n) > 1})
    if dup:
        raise PmfcValueError(f"{argument} names {dup} more than once")
    return out


def _float_array(x: Any, argument: str) -> np.ndarray:
    if isinstance(x, (str, bytes)):
        raise PmfcTypeError(f"{argument} must be an array of numbers, got the string {x!r:.60}")
    try:
        return readonly(x)
    except (TypeError, ValueError):
        raise PmfcValueError(f"{argument} must be an array of numbers, got {type(x).__name__} {x!r:.60}") from None


# --------------------------------------------------------------------------- OpenSim's processing


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    """OpenSim's ``Signal::Pad``: ``n`` rows before and after, reflected through the end rows."""
    if n <= 0:
        return a
    head = 2.0 * a[0] - a[n:0:-1]
    tail = 2.0 * a[-1] - a[-2:-n - 2:-1]
    return np.concatenate([head, a, tail])


def _spline(t: np.ndarray, y: np.ndarray) -> Any:
    """The natural quintic spline interpolating ``y`` (rows) at ``t``: third and fourth derivatives 0 at the ends."""
    zero = np.zeros(y.shape[1:])
    ends = [(3, zero), (4, zero)]
    return make_interp_spline(t, y, k=5, bc_type=(ends, ends), axis=0)


def _resample(t: np.ndarray, y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """OpenSim's ``Storage::resample(dt, 5)``: the spline at ``t0, t0 + dt, ...`` (summed), up to ``t[-1]``."""
    if (t[-1] - t[0]) / dt > _MAX_RESAMPLE:
        dt = (t[-1] - t[0]) / _MAX_RESAMPLE
    n = int((t[-1] - t[0]) / dt) + 3
    grid = np.add.accumulate(np.r_[t[0], np.full(n, dt)])  # sequential sums, as OpenSim's x += dt
    grid = grid[grid <= t[-1]]
    return grid, _spline(t, y)(grid), dt


def _butter3(dt: float, fc: float) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator of OpenSim's ``Signal::LowpassIIR`` (a third-order Butterworth)."""
    wa = math.tan(2.0 * math.pi * fc * dt / 2.0)
    wa2, wa3 = wa * wa, wa * wa * wa
    den = (wa + 1.0) * (wa * wa + wa + 1.0)
    b = np.array([wa3, 3.0 * wa3, 3.0 * wa3, wa3]) / den
    a = np.array([1.0, (3.0 * wa3 + 2.0 * wa2 - 2.0 * wa - 3.0) / den,
                  (3.0 * wa3 - 2.0 * wa2 - 2.0 * wa + 3.0) / den, (wa - 1.0) * (wa2 - wa + 1.0) / den])
    return b, a


def _iir_pass(b: np.ndarray, a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """One pass of the filter over the rows of ``x``, its first three outputs the inputs themselves."""
    y = np.array(x, dtype=float)
    for j in range(x.shape[1]):
        zi = lfiltic(b, a, y[2::-1, j], x[2::-1, j])
        y[3:, j] = lfilter(b, a, x[3:, j], zi=zi)[0]
    return y


def _lowpass_iir(y: np.ndarray, dt: float, fc: float) -> np.ndarray:
    """OpenSim's ``Signal::LowpassIIR``: the Butterworth filter forward, then backward."""
    b, a = _butter3(dt, fc)
    return _iir_pass(b, a, _iir_pass(b, a, y)[::-1])[::-1]


def _opensim_kinematics(t: np.ndarray, y: np.ndarray, in_degrees: bool, fc: float | None) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, float | None]:
    """Time, q, qd, qdd from a coordinates table as OpenSim's AnalyzeTool makes them (see the module)."""
    t_first, t_last = t[0], t[-1]
    if fc is not None:
        pad = t.shape[0] // 2
        t, y = _pad(t, pad), _pad(y, pad)
        dtmin = float(np.min(np.diff(t)))
        mean = (t[-1] - t[0]) / (t.shape[0] - 1)
        if mean - dtmin > _EPS:
            t, y, dtmin = _resample(t, y, dtmin)
        if fc >= 0.5 / dtmin:
            new = 0.49 / dtmin
            warnings.warn(f"lowpass = {fc:g} Hz is not below half the sampling rate ({0.5 / dtmin:g} Hz); "
                          f"filtering at {new:g} Hz (0.49 of the sampling rate) instead, as OpenSim does",
                          UserWarning, stacklevel=3)
            fc = new
        y = _lowpass_iir(y, dtmin, fc)
    q = y * _DEG if in_degrees else np.array(y, dtype=float)
    qd = _spline(t, q)(t, 1)
    qdd = _spline(t, qd)(t, 1)
    i0 = max(int(np.searchsorted(t, t_first, side="right")) - 1, 0)
    i1 = max(int(np.searchsorted(t, t_last, side="right")) - 1, 0)
    keep = slice(i0, i1 + 1)
    return t[keep], q[keep], qd[keep], qdd[keep], fc


# --------------------------------------------------------------------------- writing


def write_storage(path: str | Path, t: Any, columns: Sequence[str], data: Any, *, name: str = "pmfc",
                  in_degrees: bool = False) -> None:
    """Write a version-1 OpenSim storage file (``.sto``).

    The file has OpenSim's own header (the name, ``version=1``, ``nRows``,
    ``nColumns``, ``inDegrees``, ``endheader``), then ``time`` and the column labels,
    tab-separated, then one row per time; every number is written with the digits
    that read back to the same double. ``opensim.Storage``, ``opensim.TimeSeriesTable``,
    the OpenSim GUI and :func:`read_motion` read it.

    Parameters
    ----------
    path : str or Path
        The file to write (overwritten if it exists); ``.sto`` by convention (a
        ``.mot`` name works too).
    t : array_like, shape (T,)
        Times [s], strictly increasing.
    columns : sequence of str
        The column labels (coordinate names, or ``<name>_moment`` and the like for
        torques), without ``time``: distinct, non-empty and without white space.
    data : array_like, shape (T, len(columns))
        The values, finite, one row per time [in the columns' units: rad (or deg
        with ``in_degrees``), N·m, N, ...].
    name : str
        The first line of the file (the storage's name, shown by OpenSim), one line.
    in_degrees : bool
        What the header says of the angles: ``True`` writes ``inDegrees=yes``
        (the values are then taken to be in degrees), ``False`` (the default)
        ``inDegrees=no``. The values are written as given, not converted.

    Raises
    ------
    PmfcValueError
        Naming the argument: ``t`` not 1-D, empty, not finite or not strictly
        increasing; ``data`` not of shape ``(T, len(columns))`` or not finite (naming
        the column and row); ``columns`` empty, with a duplicate, an empty label, a
        label with white space, or ``time``; ``name`` empty or more than one line.
    PmfcTypeError
        ``columns``, ``name`` or ``in_degrees`` of the wrong type, or ``t`` or
        ``data`` not numbers.
    OSError
        When the file cannot be written.
    """
    cols = _names(columns, "columns")
    if not cols:
        raise PmfcValueError("columns must name at least one column")
    for k, c in enumerate(cols):
        if any(ch.isspace() for ch in c):
            raise PmfcValueError(f"columns[{k}] = {c!r} has white space, which OpenSim reads as two labels")
        if c.lower() == "time":
            raise PmfcValueError(f"columns[{k}] is {c!r}: the time column is written from t, leave it out of columns")
    if not isinstance(name, str):
        raise PmfcTypeError(f"name must be a str, got {type(name).__name__}")
    if not name.strip() or "\n" in name or "\r" in name:
        raise PmfcValueError(f"name must be one non-empty line, got {name!r:.60}")
    if name.strip().split()[0].split("=")[0] == "endheader":
        raise PmfcValueError("name must not start with 'endheader', which ends OpenSim's header")
    if not isinstance(in_degrees, (bool, np.bool_)):
        raise PmfcTypeError(f"in_degrees must be True or False, got {type(in_degrees).__name__} {in_degrees!r:.40}")
    time = _numbers(t, "t")
    if time.ndim != 1 or time.shape[0] == 0:
        raise PmfcValueError(f"t must have shape (T,) with T >= 1, got {time.shape}")
    if not np.isfinite(time).all():
        r = int(np.argmin(np.isfinite(time)))
        raise PmfcValueError(f"t must be finite; t[{r}] is {time[r]}")
    if (np.diff(time) <= 0).any():
        r = int(np.argmax(np.diff(time) <= 0)) + 1
        raise PmfcValueError(f"t must increase strictly; t[{r}] = {float(time[r])!r} does not come after "
                             f"t[{r - 1}] = {float(time[r - 1])!r}")
    values = _numbers(data, "data")
    shape = (time.shape[0], len(cols))
    if values.shape != shape:
        raise PmfcValueError(f"data must have shape (T, len(columns)) = {shape}, got {values.shape}")
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise PmfcValueError(f"data must be finite; column {cols[c]!r} at row {r} (t = {float(time[r]):g} s) "
                             f"is {float(values[r, c])}")
    out = [name.strip(), "version=1", f"nRows={shape[0]}", f"nColumns={shape[1] + 1}",
           f"inDegrees={'yes' if in_degrees else 'no'}", "endheader", "\t".join(("time", *cols))]
    out += ["\t".join(map(repr, row)) for row in np.column_stack([time, values]).tolist()]
    if not isinstance(path, (str, Path)):
        raise PmfcTypeError(f"path must be a file path (str or pathlib.Path), got {type(path).__name__}")
    try:
        with open(path, "w", encoding="utf-8", newline="\n") as f:
            f.write("\n".join(out) + "\n")
    except OSError as e:
        raise PmfcValueError(f"cannot write {path}: {e.strerror or e}") from None


def _numbers(x: Any, argument: str) -> np.ndarray:
    if isinstance(x, (str, bytes)):
        raise PmfcTypeError(f"{argument} must be an array of numbers, got the string {x!r:.60}")
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as e:
        why = "its rows have different lengths" if "inhomogeneous" in str(e) else "not numbers"
        raise PmfcTypeError(f"{argument} must be an array of numbers, got {type(x).__name__} ({why})") from None
    return a
