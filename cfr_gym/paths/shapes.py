"""Constructors of :class:`~cfr_gym.paths.geometry.Path`: line, circle, sine, waypoint spline, random.

Each returns the same dense arc-length table (see :mod:`cfr_gym.paths.geometry`), remembers its
construction parameters for :meth:`Path.to_dict`, and :func:`make_path` rebuilds any of them from
that description (a name, a dict or an existing path). Units: m, rad, 1/m.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cfr_gym.paths.geometry import FloatArray, Path, sample_parametric, table_segments, uniform_arc_grid

DEFAULT_C_MAX = 2.9
"""Default curvature bound [1/m] of :func:`random_path` (the robot's feasible |curvature|)."""

# Slack [1/m] when comparing a path's curvature with a bound, so that a path built exactly at the
# bound (a circle of radius 1 / c_max) is not rejected for rounding.
_CURVATURE_SLACK = 1e-9

# Random curvature profile: number of sinusoids and their wavelength range [m] (shorter would ask
# for curvature changes faster than the frame can follow; longer is barely distinguishable from a
# constant).
_RANDOM_TERMS = 3
_RANDOM_WAVELENGTHS = (1.0, 4.0)
_RANDOM_SCALE = (0.3, 1.0)

# Random paths are integrated on a grid this many times finer than the table.
_RANDOM_DENSE_FACTOR = 20


# --- validation helpers --------------------------------------------------------------------------


def _positive(value: float, label: str) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise ValueError(f"{label} must be a positive finite number, got {value!r}")
    return number


def _finite(value: float, label: str) -> float:
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{label} must be finite, got {value!r}")
    return number


def _point(value: ArrayLike, label: str) -> tuple[float, float]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{label} must be a finite (x, y) pair in m, got {value!r}")
    return float(arr[0]), float(arr[1])


def check_curvature(path: Path, c_max: float) -> Path:
    """Return ``path`` if its max |curvature| is at most ``c_max`` [1/m] (+1e-9), else raise ValueError.

    The message names the path, the offending curvature and where it occurs.
    """
    bound = _positive(c_max, "c_max")
    if path.max_abs_curvature > bound + _CURVATURE_SLACK:
        where = float(path.s[int(np.argmax(np.abs(path.curvature)))])
        raise ValueError(
            f"{path.name} path is too tight: max |curvature| {path.max_abs_curvature:.3g} 1/m "
            f"at s = {where:.3g} m exceeds c_max = {bound:.3g} 1/m"
        )
    return path


def _rotation(heading: float) -> FloatArray:
    c, s = math.cos(heading), math.sin(heading)
    return np.array([[c, -s], [s, c]])


def _align_heading(heading: FloatArray, wanted_start: float) -> FloatArray:
    """Shift an unwrapped heading [rad] by whole turns so that it starts next to ``wanted_start``."""
    return heading + 2.0 * math.pi * round((wanted_start - heading[0]) / (2.0 * math.pi))


# --- shapes --------------------------------------------------------------------------------------


def line(length: float = 5.0, start: ArrayLike = (0.0, 0.0), heading: float = 0.0) -> Path:
    """Straight line of ``length`` [m] from ``start`` (x, y) [m] in direction ``heading`` [rad]."""
    length = _positive(length, "line length")
    sx, sy = _point(start, "line start")
    heading = _finite(heading, "line heading")
    s, _ = uniform_arc_grid([length])
    return Path(
        s=s,
        x=sx + s * math.cos(heading),
        y=sy + s * math.sin(heading),
        heading=np.full_like(s, heading),
        curvature=np.zeros_like(s),
        name="line",
        spec={"type": "line", "length": length, "start": [sx, sy], "heading": heading},
    )


def circle(radius: float = 1.0, start: ArrayLike = (0.0, 0.0), heading: float = 0.0, turns: float = 1.0) -> Path:
    """Anticlockwise circle of ``radius`` [m] through ``start`` (x, y) [m] with initial tangent ``heading`` [rad].

    The centre lies ``radius`` to the left of the start (``(0, radius)`` with the defaults); the
    curvature is ``1 / radius``. ``turns`` (> 0) sets the length ``2 pi radius turns``; the path is
    ``closed`` when ``turns`` is a whole number.
    """
    radius = _positive(radius, "circle radius")
    sx, sy = _point(start, "circle start")
    heading = _finite(heading, "circle heading")
    turns = _positive(turns, "circle turns")
    cx, cy = sx - radius * math.sin(heading), sy + radius * math.cos(heading)
    s, _ = uniform_arc_grid([2.0 * math.pi * radius * turns])
    angle = heading + s / radius
    return Path(
        s=s,
        x=cx + radius * np.sin(angle),
        y=cy - radius * np.cos(angle),
        heading=angle,
        curvature=np.full_like(s, 1.0 / radius),
        closed=abs(turns - round(turns)) < 1e-12,
        name="circle",
        spec={"type": "circle", "radius": radius, "start": [sx, sy], "heading": heading, "turns": turns},
    )


def sine(
    amplitude: float = 0.25,
    wavelength: float = 3.0,
    length_x: float = 6.0,
    start: ArrayLike = (0.0, 0.0),
    heading: float = 0.0,
) -> Path:
    """Sine wave ``y = amplitude sin(2 pi x / wavelength)`` [m], ``x`` from 0 to ``length_x`` [m].

    ``x`` and ``y`` are in the path's local frame, placed at ``start`` (x, y) [m] with its x axis
    along ``heading`` [rad]. The arc length is integrated numerically (see
    :func:`~cfr_gym.paths.geometry.sample_parametric`); the curvature is analytic, with
    ``|curvature|`` = ``amplitude (2 pi / wavelength)^2`` at the crests.
    """
    amplitude = _finite(amplitude, "sine amplitude")
    wavelength = _positive(wavelength, "sine wavelength")
    length_x = _positive(length_x, "sine length_x")
    sx, sy = _point(start, "sine start")
    heading = _finite(heading, "sine heading")
    k = 2.0 * math.pi / wavelength
    rotation = _rotation(heading)

    def curve(t: FloatArray, order: int) -> FloatArray:
        if order == 0:
            local = np.stack((t, amplitude * np.sin(k * t)), axis=1)
        elif order == 1:
            local = np.stack((np.ones_like(t), amplitude * k * np.cos(k * t)), axis=1)
        else:
            local = np.stack((np.zeros_like(t), -amplitude * k * k * np.sin(k * t)), axis=1)
        rotated = local @ rotation.T
        return rotated + np.array([sx, sy]) if order == 0 else rotated

    s, x, y, tangent, curvature = sample_parametric(curve, [0.0, length_x])
    return Path(
        s=s,
        x=x,
        y=y,
        heading=_align_heading(tangent, heading + math.atan(amplitude * k)),
        curvature=curvature,
        name="sine",
        spec={
            "type": "sine",
            "amplitude": amplitude,
            "wavelength": wavelength,
            "length_x": length_x,
            "start": [sx, sy],
            "heading": heading,
        },
    )


def _waypoint_array(points: ArrayLike, closed: bool) -> FloatArray:
    """``points`` as a validated (n, 2) array [m]; ValueError naming the problem otherwise."""
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"waypoints points must be an (n, 2) array of (x, y) in m: {error}") from None
    if arr.size == 0:
        raise ValueError("waypoints path needs at least 2 points, got 0")
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"waypoints points must have shape (n, 2), got shape {arr.shape}")
    n = arr.shape[0]
    if n < 2:
        raise ValueError(f"waypoints path needs at least 2 points, got {n}")
    if closed and n < 3:
        raise ValueError(f"closed waypoints path needs at least 3 points, got {n}")
    bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
    if bad.size:
        raise ValueError(f"waypoints points must be finite: point {bad[0]} is {arr[bad[0]].tolist()}")
    gaps = np.linalg.norm(np.diff(arr, axis=0), axis=1)
    # Zero-length chords make the chord-length parameter stall, so the spline is undefined there.
    duplicate = np.flatnonzero(gaps < 1e-9)
    if duplicate.size:
        i = int(duplicate[0])
        raise ValueError(f"waypoints points {i} and {i + 1} are the same point {arr[i].tolist()}")
    if closed and np.linalg.norm(arr[-1] - arr[0]) < 1e-9:
        raise ValueError(
            f"closed waypoints path: the last point {n - 1} repeats the first; "
            "leave it out (closed=True joins the ends)"
        )
    return arr


def waypoints(points: ArrayLike, *, c_max: float | None = None, closed: bool = False) -> Path:
    """Smooth cubic spline through ``points`` ((n, 2), [m]) in their order.

    The spline is parameterised by chord length (cumulative distance between the points), which
    keeps it from overshooting where points are unevenly spaced. With ``closed=True`` it is a
    periodic spline back to the first point (C2 across the join). Two points give a straight line.
    Every waypoint is a table sample, so the path passes exactly through them.

    Raises ValueError for fewer than 2 points, a wrong shape, non-finite values, consecutive
    duplicate points, or (with ``c_max`` [1/m]) a spline whose max |curvature| exceeds ``c_max``.
    """
    if not isinstance(closed, bool | np.bool_):
        # bool("no") is True: a string or a number here would silently mean a closed loop
        raise ValueError(f"waypoints 'closed' must be True or False, got {closed!r}")
    closed = bool(closed)
    arr = _waypoint_array(points, closed)
    knots_xy = np.vstack((arr, arr[:1])) if closed else arr
    chord = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(knots_xy, axis=0), axis=1))))
    from scipy.interpolate import CubicSpline  # deferred: scipy.interpolate loads scipy.optimize (~0.2 s)

    spline = CubicSpline(chord, knots_xy, axis=0, bc_type="periodic" if closed else "not-a-knot")

    def curve(t: FloatArray, order: int) -> FloatArray:
        return spline(t, order)

    try:
        s, x, y, tangent, curvature = sample_parametric(curve, chord.tolist())
    except ValueError as error:
        raise ValueError(f"waypoints path is degenerate: {error}") from None
    path = Path(
        s=s,
        x=x,
        y=y,
        heading=tangent,
        curvature=curvature,
        closed=closed,
        name="waypoints",
        spec={"type": "waypoints", "points": arr.tolist(), "closed": closed},
    )
    return path if c_max is None else check_curvature(path, c_max)


def _phase_columns(s: FloatArray, wavelengths: FloatArray, phases: FloatArray) -> list[FloatArray]:
    """``2 pi s / w_i + p_i`` [rad] at arc lengths ``s`` [m], one contiguous array per sinusoid.

    One 1-D array per term rather than an ``(n, 3)`` array: the same products and sums, with numpy's
    fast contiguous loops (an ``(n, 3)`` array's 3-long rows make each operation several times slower).
    """
    omega = 2.0 * math.pi / wavelengths
    return [s * omega[i] + phases[i] for i in range(omega.size)]


def _sum_terms(terms: list[FloatArray]) -> FloatArray:
    """``((0 + t_0) + t_1) + t_2 ...``: ``np.sum(axis=1)`` of the ``(n, 3)`` stack, bit for bit.

    NumPy adds a 3-column array's columns left to right onto +0.0 (so three -0.0 sum to +0.0);
    the same order here keeps every seed's random path the one earlier releases drew.
    """
    total = 0.0 + terms[0]
    for term in terms[1:]:
        total = total + term
    return total


def _curvature_profile(
    s: FloatArray, amplitudes: FloatArray, wavelengths: FloatArray, phases: FloatArray
) -> FloatArray:
    """``k(s) = sum_i a_i sin(2 pi s / w_i + p_i)`` [1/m] at arc lengths ``s`` [m]."""
    columns = _phase_columns(s, wavelengths, phases)
    return _sum_terms([amplitudes[i] * np.sin(column) for i, column in enumerate(columns)])


def _peak_curvature(dense: FloatArray, amplitudes: FloatArray, wavelengths: FloatArray, phases: FloatArray) -> float:
    """``max |k|`` [1/m] over the fine grid ``dense`` [m], the very value a full evaluation gives.

    The profile is evaluated on the table's samples (every ``_RANDOM_DENSE_FACTOR``-th) first. Its
    slope is at most ``L = sum_i |a_i| 2 pi / w_i`` [1/m^2], so a fine sample lies within ``L h / 2``
    of the nearer table sample's value (``h`` [m] the table spacing): only the table intervals whose
    bound reaches the largest table value can hold a larger one, and only their fine samples are
    evaluated (typically a few percent of the grid). Each value is computed as the full grid's.
    """
    stride = _RANDOM_DENSE_FACTOR
    table = np.abs(_curvature_profile(dense[::stride], amplitudes, wavelengths, phases))
    best = float(np.max(table))
    if table.size < 2:
        return best
    slope = float(np.sum(np.abs(amplitudes) * (2.0 * math.pi / wavelengths)))
    # slack far above rounding (1e-16 of the amplitudes), far below the curvature scale
    reach = 0.5 * slope * float(np.max(np.diff(dense[::stride]))) + 1e-9 * (1.0 + float(np.sum(np.abs(amplitudes))))
    intervals = np.flatnonzero(np.maximum(table[:-1], table[1:]) + reach >= best)
    inside = (intervals[:, None] * stride + np.arange(1, stride)).ravel()
    return max(best, float(np.max(np.abs(_curvature_profile(dense[inside], amplitudes, wavelengths, phases)))))


def _dense_grid(length: float) -> FloatArray:
    return np.linspace(0.0, length, _RANDOM_DENSE_FACTOR * table_segments(length) + 1)


def _profile_path(
    length: float, amplitudes: FloatArray, wavelengths: FloatArray, phases: FloatArray, spec: dict[str, Any]
) -> Path:
    """Path from (0, 0), heading 0, with curvature ``sum_i a_i sin(2 pi s / w_i + p_i)`` over ``length`` [m].

    The heading is the exact integral of the profile; the position is integrated from it by the
    trapezoid rule on a grid 20x finer than the table (error ~1e-8 m), then subsampled.
    """
    dense = _dense_grid(length)
    omega = 2.0 * math.pi / wavelengths
    columns = _phase_columns(dense, wavelengths, phases)
    gain = amplitudes / omega
    start = np.cos(phases)
    heading = _sum_terms([gain[i] * (start[i] - np.cos(column)) for i, column in enumerate(columns)])
    step = np.diff(dense)
    # cos and sin of each dense heading once; the trapezoid averages neighbours
    cos_heading, sin_heading = np.cos(heading), np.sin(heading)
    x = np.concatenate(([0.0], np.cumsum(0.5 * (cos_heading[1:] + cos_heading[:-1]) * step)))
    y = np.concatenate(([0.0], np.cumsum(0.5 * (sin_heading[1:] + sin_heading[:-1]) * step)))
    every = slice(None, None, _RANDOM_DENSE_FACTOR)
    return Path(
        s=dense[every],
        x=x[every],
        y=y[every],
        heading=heading[every],
        curvature=_curvature_profile(dense[every], amplitudes, wavelengths, phases),
        name="random",
        spec=spec,
    )


def random_path(
    rng: np.random.Generator,
    *,
    length: float = 6.0,
    c_max: float = DEFAULT_C_MAX,
    curvature_fraction: float = 0.6,
) -> Path:
    """Seeded smooth random path of ``length`` [m] from (0, 0) with heading 0.

    The curvature is a sum of 3 sinusoids in arc length with random amplitudes, wavelengths
    (1 m to 4 m) and phases, scaled so that its max |k| over the path is a random fraction in
    [0.3, 1] of ``curvature_fraction * c_max`` [1/m] (so paths vary in tightness but never exceed
    the bound). The same ``rng`` state gives the identical path; :meth:`Path.to_dict` records the
    drawn profile so :func:`make_path` can rebuild it without the generator.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"random_path needs a numpy.random.Generator, got {type(rng).__name__}")
    length = _positive(length, "random path length")
    c_max = _positive(c_max, "random path c_max")
    curvature_fraction = _positive(curvature_fraction, "random path curvature_fraction")
    if curvature_fraction > 1.0:
        raise ValueError(f"random path curvature_fraction must be in (0, 1], got {curvature_fraction!r}")
    amplitudes = rng.uniform(-1.0, 1.0, _RANDOM_TERMS)
    wavelengths = rng.uniform(*_RANDOM_WAVELENGTHS, _RANDOM_TERMS)
    phases = rng.uniform(0.0, 2.0 * math.pi, _RANDOM_TERMS)
    scale = float(rng.uniform(*_RANDOM_SCALE))
    # Normalise on the fine grid, whose samples include the table's, so the table cannot exceed it.
    peak = _peak_curvature(_dense_grid(length), amplitudes, wavelengths, phases)
    if peak > 0.0:
        amplitudes = amplitudes * (scale * curvature_fraction * c_max / peak)
    spec = {
        "type": "random",
        "length": length,
        "c_max": c_max,
        "curvature_fraction": curvature_fraction,
        "scale": scale,
        "amplitudes": amplitudes.tolist(),
        "wavelengths": wavelengths.tolist(),
        "phases": phases.tolist(),
    }
    return _profile_path(length, amplitudes, wavelengths, phases, spec)


# --- parsing -------------------------------------------------------------------------------------

_PROFILE_KEYS = ("amplitudes", "wavelengths", "phases")

_ALLOWED_KEYS: dict[str, frozenset[str]] = {
    "line": frozenset({"length", "start", "heading"}),
    "circle": frozenset({"radius", "start", "heading", "turns", "length"}),
    "sine": frozenset({"amplitude", "wavelength", "length_x", "start", "heading", "length"}),
    "waypoints": frozenset({"points", "closed", "length"}),
    "random": frozenset({"length", "c_max", "curvature_fraction", "scale", *_PROFILE_KEYS}),
}
_COMMON_KEYS = frozenset({"type", "name"})


def _build_random(params: dict[str, Any], rng: np.random.Generator | None, c_max: float | None) -> Path:
    """Random path from a spec: rebuilt from a recorded profile, or drawn from ``rng``."""
    given = [key for key in _PROFILE_KEYS if key in params]
    if given:
        if len(given) != len(_PROFILE_KEYS):
            raise ValueError(f"random path spec needs all of {', '.join(_PROFILE_KEYS)} to rebuild a profile")
        profile = [np.asarray(params[key], dtype=np.float64) for key in _PROFILE_KEYS]
        if any(p.shape != (_RANDOM_TERMS,) or not np.all(np.isfinite(p)) for p in profile):
            raise ValueError(f"random path {', '.join(_PROFILE_KEYS)} must each be {_RANDOM_TERMS} finite numbers")
        length = _positive(params.get("length", 6.0), "random path length")
        spec = {"type": "random", "length": length, **{k: v for k, v in params.items() if k != "length"}}
        spec.update({key: p.tolist() for key, p in zip(_PROFILE_KEYS, profile, strict=True)})
        amplitudes, wavelengths, phases = profile
        return _profile_path(length, amplitudes, wavelengths, phases, spec)
    if "scale" in params:
        raise ValueError("random path 'scale' is drawn from rng; it is accepted only with a recorded profile")
    if rng is None:
        raise ValueError("a 'random' path needs rng (a numpy.random.Generator): make_path('random', rng=...)")
    options = {key: params[key] for key in ("length", "c_max", "curvature_fraction") if key in params}
    if "c_max" not in options and c_max is not None:
        options["c_max"] = c_max
    return random_path(rng, **options)


_BUILDERS: dict[str, Callable[..., Path]] = {"line": line, "circle": circle, "sine": sine, "waypoints": waypoints}


def make_path(
    spec: str | Mapping[str, Any] | Path, *, rng: np.random.Generator | None = None, c_max: float | None = None
) -> Path:
    """A :class:`Path` from a name, a dict description or an existing path.

    ``spec`` may be:

    * ``"line"``, ``"sine"``, ``"circle"``: that shape with its default parameters;
    * ``"random"``: :func:`random_path` drawn from ``rng`` (required), bounded by ``c_max`` if given;
    * a dict with ``"type"`` and that constructor's parameters, e.g. ``{"type": "circle",
      "radius": 1.5}`` or ``{"type": "waypoints", "points": [[0, 0], [1, 0.5]], "closed": False}``,
      plus an optional ``"name"``. The output of :meth:`Path.to_dict` is accepted: its derived
      ``"length"`` is checked against the rebuilt path, and a random path's recorded profile is
      rebuilt without ``rng``;
    * a :class:`Path`, returned as is.

    With ``c_max`` [1/m], a path whose max |curvature| exceeds it (+1e-9) raises ValueError.
    Unknown types or keys raise ValueError listing the allowed ones.
    """
    if isinstance(spec, Path):
        return spec if c_max is None else check_curvature(spec, c_max)
    if isinstance(spec, str):
        spec = {"type": spec}
    if not isinstance(spec, Mapping):
        raise TypeError(f"path spec must be a name, a dict or a Path, got {type(spec).__name__}")
    params = dict(spec)
    kind = params.pop("type", None)
    if kind not in _ALLOWED_KEYS:
        allowed = ", ".join(sorted(_ALLOWED_KEYS))
        raise ValueError(f"unknown path type {kind!r}; allowed types: {allowed}")
    unknown = sorted(set(params) - _ALLOWED_KEYS[kind] - _COMMON_KEYS)
    if unknown:
        allowed = ", ".join(sorted(_ALLOWED_KEYS[kind] | _COMMON_KEYS))
        raise ValueError(f"unknown key(s) {', '.join(map(repr, unknown))} for a {kind!r} path; allowed keys: {allowed}")
    name = params.pop("name", None)

    if kind == "random":
        path = _build_random(params, rng, c_max)
    else:
        # For these shapes "length" is derived (to_dict records it): check it rather than pass it on.
        recorded_length = params.pop("length", None) if kind != "line" else None
        if kind == "waypoints" and "points" not in params:
            raise ValueError("a 'waypoints' path spec needs 'points': [[x, y], ...] in m")
        path = _BUILDERS[kind](**params)
        if recorded_length is not None and not math.isclose(
            float(recorded_length), path.length, rel_tol=1e-9, abs_tol=1e-9
        ):
            raise ValueError(
                f"{kind} path spec says length {float(recorded_length):.9g} m "
                f"but its parameters give {path.length:.9g} m"
            )
    if name is not None:
        path = dataclasses.replace(path, name=str(name))
    return path if c_max is None else check_curvature(path, c_max)
