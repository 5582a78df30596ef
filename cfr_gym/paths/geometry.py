"""The :class:`Path` type: a smooth directed planar curve as a dense arc-length table.

Representation
--------------
Every path, whatever shape it came from (line, circle, sine, spline through waypoints, random
curvature profile), is stored the same way: a table of ``M`` samples at increasing arc length
``s`` [m] (``s[0] = 0``, spacing at most :data:`MAX_SPACING` = 5 mm) holding the position ``x``,
``y`` [m], the tangent direction ``heading`` [rad] (unwrapped, so it is continuous and can be
interpolated linearly) and the signed ``curvature`` [1/m] (positive = turning left).

Why a table rather than one class per analytic shape:

* one representation and one set of queries for every shape, so the environment and the
  controllers never branch on the kind of path;
* the table is a plain ``(M, 5)`` float64 array (:meth:`Path.table`), cheap to copy into the batch
  arrays that the compiled simulation kernels read;
* the nearest-point search (:meth:`Path.nearest`) can look only at the samples near the previous
  projection, which keeps progress continuous and stops paths that cross themselves (a figure
  eight) from jumping to the other branch.

Queries between samples interpolate linearly. At 5 mm spacing the chord of a 1/m curve deviates
from the arc by at most ``ds**2 * k / 8`` = 3 um, far below anything the robot can resolve.
"""

from __future__ import annotations

import copy
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cfr_gym.model.angles import wrap_angle

FloatArray = NDArray[np.float64]
FloatOrArray = float | FloatArray

MAX_SPACING = 0.005
"""Largest arc-length spacing [m] between consecutive table samples."""

# The parametric shapes (sine, spline) are integrated on a grid this many times finer than the
# table, so that the numerical arc length is accurate far beyond the table's own resolution.
_DENSE_FACTOR = 20

# Arc lengths this close outside [0, length] [m] are rounding, not a caller's mistake: clamp them.
_S_TOLERANCE = 1e-9

# How far apart the end and the start of a closed path may be [m].
_CLOSURE_TOLERANCE = 1e-6
#: the largest |x| or |y| of a path sample [m]. Farther out the robot's pose and the path's table
#: lose digits the 2 cm parking and mm path figures need (a sine at 1e7 m from the origin already
#: changes the fifth digit of the observation); shift such a path to the origin instead.
MAX_COORDINATE = 1.0e5


class FrenetErrors(NamedTuple):
    """Pose errors relative to the path point at a given arc length.

    Attributes:
        lateral: signed offset [m] normal to the path, positive = left of the path direction.
        heading_error: robot heading minus path heading [rad], wrapped to (-pi, pi].
        longitudinal: offset [m] along the path tangent, positive = ahead of the path point; zero
            when the path point is the robot's orthogonal projection (see :meth:`Path.nearest`).
    """

    lateral: FloatOrArray
    heading_error: FloatOrArray
    longitudinal: FloatOrArray


def _frozen_column(values: ArrayLike, label: str) -> FloatArray:
    column = np.array(values, dtype=np.float64, copy=True)
    if column.ndim != 1:
        raise ValueError(f"Path {label} must be one-dimensional, got shape {column.shape}")
    if not np.all(np.isfinite(column)):
        raise ValueError(f"Path {label} must be finite")
    column.setflags(write=False)
    return column


def _scalar_or_array(values: FloatArray) -> FloatOrArray:
    return float(values) if values.ndim == 0 else values


_COLUMNS = ("s", "x", "y", "heading", "curvature")


@dataclass(frozen=True, eq=False)
class Path:
    """A smooth directed planar curve sampled densely by arc length (see the module docstring).

    Build paths with the constructors in :mod:`cfr_gym.paths` (``line``, ``circle``, ``sine``,
    ``waypoints``, ``random_path``, ``make_path``); constructing one directly from arrays is
    allowed and validated. The arrays are copied and made read-only.

    Attributes:
        s: arc length of each sample [m], strictly increasing from 0, spacing <= 5 mm.
        x: x of each sample [m].
        y: y of each sample [m].
        heading: tangent direction of each sample [rad], unwrapped (continuous).
        curvature: signed curvature of each sample [1/m], positive = turning left.
        closed: True when the path is a loop whose end meets its start.
        name: "line", "sine", "circle", "waypoints", "random" or a user-given name.
        spec: JSON-serialisable construction parameters, ``"type"`` included (see :meth:`to_dict`).
    """

    s: FloatArray
    x: FloatArray
    y: FloatArray
    heading: FloatArray
    curvature: FloatArray
    closed: bool = False
    name: str = "custom"
    spec: Mapping[str, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        # Frozen dataclass: object.__setattr__ is the sanctioned way to normalise fields here.
        for label in ("s", "x", "y", "heading", "curvature"):
            object.__setattr__(self, label, _frozen_column(getattr(self, label), label))
        sizes = {label: getattr(self, label).size for label in ("s", "x", "y", "heading", "curvature")}
        if len(set(sizes.values())) != 1:
            raise ValueError(f"Path arrays must have equal lengths, got {sizes}")
        if self.s.size < 2:
            raise ValueError(f"Path needs at least 2 samples, got {self.s.size}")
        if self.s[0] != 0.0:
            raise ValueError(f"Path s must start at 0, got s[0] = {self.s[0]} m")
        steps = np.diff(self.s)
        if np.any(steps <= 0.0):
            raise ValueError("Path s must be strictly increasing")
        if steps.max() > MAX_SPACING * (1.0 + 1e-9):
            raise ValueError(f"Path s spacing must be at most {MAX_SPACING} m, got {steps.max():.6g} m")
        reach = max(float(np.max(np.abs(self.x))), float(np.max(np.abs(self.y))))
        if reach > MAX_COORDINATE:
            raise ValueError(f"Path x and y must lie within +-{MAX_COORDINATE:g} m of the origin, got a sample "
                             f"{reach:.6g} m out: shift the path towards the origin")  # fmt: skip
        gap = math.hypot(self.x[-1] - self.x[0], self.y[-1] - self.y[0])
        if self.closed and gap > _CLOSURE_TOLERANCE:
            raise ValueError(f"closed Path must end where it starts, but its ends are {gap:.3g} m apart")
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "spec", copy.deepcopy(dict(self.spec)))

    def __eq__(self, other: object) -> bool:
        """Value equality: the same samples (s, x, y, heading, curvature), closure, name and spec."""
        if not isinstance(other, Path):
            return NotImplemented
        if self is other:
            return True
        return (
            self.closed == other.closed
            and self.name == other.name
            and all(np.array_equal(getattr(self, c), getattr(other, c)) for c in _COLUMNS)
            and dict(self.spec) == dict(other.spec)
        )

    def __hash__(self) -> int:
        # the arrays are read-only; equal paths have the same name, closure, sample count and length
        return hash((self.name, self.closed, self.s.size, self.length))

    def __repr__(self) -> str:
        return (
            f"Path(name={self.name!r}, length={self.length:.4g} m, samples={self.s.size}, "
            f"closed={self.closed}, max_abs_curvature={self.max_abs_curvature:.4g} 1/m)"
        )

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self.s[-1])

    @property
    def max_abs_curvature(self) -> float:
        """Largest |curvature| over the table samples [1/m]."""
        return float(np.max(np.abs(self.curvature)))

    @property
    def spacing(self) -> float:
        """Largest arc-length step between consecutive samples [m] (at most 5 mm)."""
        return float(np.max(np.diff(self.s)))

    # --- queries by arc length -------------------------------------------------------------------

    def _arc_length(self, s: ArrayLike) -> FloatArray:
        """``s`` [m] as an array, checked to lie in [0, length] (rounding-level excess is clamped)."""
        arr = np.asarray(s, dtype=np.float64)
        if np.any(np.isnan(arr)):
            raise ValueError("arc length s must not be NaN")
        outside = (arr < -_S_TOLERANCE) | (arr > self.length + _S_TOLERANCE)
        if np.any(outside):
            bad = float(arr[outside].flat[0])
            raise ValueError(
                f"arc length s = {bad:.6g} m is outside the path's range [0, {self.length:.6g}] m"
                + (" (closed path: the caller maps laps back into this range)" if self.closed else "")
            )
        return np.clip(arr, 0.0, self.length)

    def position(self, s: ArrayLike) -> FloatArray:
        """Position (x, y) [m] at arc length ``s`` [m]; shape ``s.shape + (2,)``."""
        arr = self._arc_length(s)
        return np.stack((np.interp(arr, self.s, self.x), np.interp(arr, self.s, self.y)), axis=-1)

    def heading_at(self, s: ArrayLike) -> FloatOrArray:
        """Unwrapped tangent direction [rad] at arc length ``s`` [m]."""
        return _scalar_or_array(np.asarray(np.interp(self._arc_length(s), self.s, self.heading)))

    def curvature_at(self, s: ArrayLike) -> FloatOrArray:
        """Signed curvature [1/m] at arc length ``s`` [m], positive = turning left."""
        return _scalar_or_array(np.asarray(np.interp(self._arc_length(s), self.s, self.curvature)))

    def pose_at(self, s: ArrayLike) -> FloatArray:
        """Pose (x [m], y [m], heading [rad]) at arc length ``s`` [m]; shape ``s.shape + (3,)``."""
        arr = self._arc_length(s)
        return np.stack(
            (
                np.interp(arr, self.s, self.x),
                np.interp(arr, self.s, self.y),
                np.interp(arr, self.s, self.heading),
            ),
            axis=-1,
        )

    # --- projection ------------------------------------------------------------------------------

    def nearest(self, point: ArrayLike, s_hint: float | None = None, window: float = 0.5) -> float:
        """Arc length [m] of the path point nearest to ``point`` = (x, y) [m].

        Without ``s_hint`` every table sample is a candidate. With it, only the samples whose arc
        length lies in ``[s_hint - window, s_hint + window]`` [m] are: a robot's projection moves
        continuously, and a local search keeps it on its own branch where the path crosses itself.

        The best sample is then refined by orthogonal projection onto its two adjacent table
        segments, and polished by a few Newton steps on the condition "the offset from the path
        point is normal to the path heading", so the result varies continuously with ``point`` and
        agrees with :meth:`frenet_errors` / :meth:`pose_from_errors`. The result is clamped to
        [0, length]; for a closed path the window does not wrap past the ends (the caller handles laps).
        """
        p = np.asarray(point, dtype=np.float64)
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise ValueError(f"nearest: point must be a finite (x, y) pair, got {point!r}")
        if not (math.isfinite(window) and window > 0.0):
            raise ValueError(f"nearest: window must be a positive finite length in m, got {window!r}")
        first, last = 0, self.s.size - 1
        if s_hint is not None:
            if not math.isfinite(s_hint):
                raise ValueError(f"nearest: s_hint must be finite, got {s_hint!r}")
            first = int(np.searchsorted(self.s, s_hint - window, side="left"))
            last = int(np.searchsorted(self.s, s_hint + window, side="right")) - 1
            if first > last:  # window narrower than the spacing, or entirely off the path
                first = last = int(np.argmin(np.abs(self.s - np.clip(s_hint, 0.0, self.length))))
        dx = self.x[first : last + 1] - p[0]
        dy = self.y[first : last + 1] - p[1]
        best = first + int(np.argmin(dx * dx + dy * dy))
        return self._polish(p, self._project_on_adjacent_segments(p, best))

    def _project_on_adjacent_segments(self, p: FloatArray, i: int) -> float:
        """Arc length [m] of the projection of ``p`` onto the table segments either side of sample ``i``."""
        best_s, best_d2 = float(self.s[i]), math.inf
        for j in (i - 1, i):
            if j < 0 or j + 1 >= self.s.size:
                continue
            ax, ay = self.x[j], self.y[j]
            ex, ey = self.x[j + 1] - ax, self.y[j + 1] - ay
            t = min(1.0, max(0.0, ((p[0] - ax) * ex + (p[1] - ay) * ey) / (ex * ex + ey * ey)))
            d2 = (ax + t * ex - p[0]) ** 2 + (ay + t * ey - p[1]) ** 2
            if d2 < best_d2:
                best_s, best_d2 = float(self.s[j] + t * (self.s[j + 1] - self.s[j])), d2
        return best_s

    def _polish(self, p: FloatArray, s: float, iterations: int = 3) -> float:
        """Newton steps on ``longitudinal(s) = 0`` from ``s`` [m], each limited to one table spacing.

        The chord projection is continuous but its tangent is the chord's, not the interpolated
        heading's; these steps make the lateral offset exactly normal to :meth:`heading_at`. The
        derivative of the longitudinal offset is ``-(1 - k * lateral)``; near the centre of curvature
        (``k * lateral`` close to 1) the projection is ill-conditioned and the chord answer is kept.
        """
        step_limit = self.spacing
        for _ in range(iterations):
            errors = self.frenet_errors(p[0], p[1], 0.0, s)
            slope = 1.0 - float(self.curvature_at(s)) * float(errors.lateral)
            if slope < 0.1:
                break
            step = min(step_limit, max(-step_limit, float(errors.longitudinal) / slope))
            s = min(self.length, max(0.0, s + step))
            if abs(step) < 1e-12:
                break
        return s

    # --- Frenet frame ----------------------------------------------------------------------------

    def frenet_errors(self, x: ArrayLike, y: ArrayLike, phi: ArrayLike, s: ArrayLike) -> FrenetErrors:
        """Errors of the pose (``x``, ``y`` [m], ``phi`` [rad]) relative to the path point at ``s`` [m].

        Vectorised: the inputs broadcast together. See :class:`FrenetErrors` for the sign
        conventions (lateral positive = robot left of the path direction).
        """
        arr = self._arc_length(s)
        h = np.interp(arr, self.s, self.heading)
        dx = np.asarray(x, dtype=np.float64) - np.interp(arr, self.s, self.x)
        dy = np.asarray(y, dtype=np.float64) - np.interp(arr, self.s, self.y)
        cos_h, sin_h = np.cos(h), np.sin(h)
        lateral = np.asarray(-sin_h * dx + cos_h * dy)
        longitudinal = np.asarray(cos_h * dx + sin_h * dy)
        heading_error = np.asarray(wrap_angle(np.asarray(phi, dtype=np.float64) - h))
        return FrenetErrors(_scalar_or_array(lateral), _scalar_or_array(heading_error), _scalar_or_array(longitudinal))

    def pose_from_errors(
        self, s: ArrayLike, lateral: ArrayLike, heading_error: ArrayLike
    ) -> tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
        """The pose (x [m], y [m], phi [rad]) offset ``lateral`` [m] to the left of the path point at
        ``s`` [m] and turned ``heading_error`` [rad] from its heading: the inverse of :meth:`frenet_errors`.

        Vectorised: the inputs broadcast together. ``phi`` is not wrapped (it continues the
        unwrapped path heading).
        """
        arr = self._arc_length(s)
        h = np.interp(arr, self.s, self.heading)
        offset = np.asarray(lateral, dtype=np.float64)
        x = np.asarray(np.interp(arr, self.s, self.x) - offset * np.sin(h))
        y = np.asarray(np.interp(arr, self.s, self.y) + offset * np.cos(h))
        phi = np.asarray(h + np.asarray(heading_error, dtype=np.float64))
        return _scalar_or_array(x), _scalar_or_array(y), _scalar_or_array(phi)

    # --- export ----------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description: ``{"type": ..., construction parameters..., "length": ...}``.

        For the built-in shapes :func:`cfr_gym.paths.make_path` rebuilds the same path from it. A
        ``"name"`` entry appears only when the name differs from the type.
        """
        description: dict[str, Any] = {"type": "custom", **copy.deepcopy(dict(self.spec))}
        if self.name != description["type"]:
            description["name"] = self.name
        description["length"] = self.length
        return description

    def table(self) -> FloatArray:
        """A fresh C-contiguous ``(M, 5)`` float64 array with columns (s, x, y, heading, curvature)."""
        return np.ascontiguousarray(np.column_stack((self.s, self.x, self.y, self.heading, self.curvature)))


# --- building tables -----------------------------------------------------------------------------


def table_segments(length: float) -> int:
    """Number of equal table steps for a piece of ``length`` [m]: the fewest with a step below 5 mm.

    The 1e-9 margin keeps the step strictly below :data:`MAX_SPACING` even after the rounding of
    ``s[i+1] - s[i]`` (a piece of exactly 5 m gets 1001 steps, not 1000 steps of 5 mm + 1 ulp).
    """
    return max(1, math.ceil(length / MAX_SPACING * (1.0 + 1e-9)))


def uniform_arc_grid(piece_lengths: Sequence[float]) -> tuple[FloatArray, list[int]]:
    """Arc lengths [m] splitting consecutive pieces of the given lengths [m] into equal steps <= 5 mm.

    Returns the grid and the index of each piece boundary in it (so that, for a spline, the
    waypoints themselves are table samples).
    """
    grid = [np.zeros(1)]
    boundaries = [0]
    offset = 0.0
    for piece in piece_lengths:
        steps = table_segments(piece)
        grid.append(offset + np.linspace(0.0, piece, steps + 1)[1:])
        offset += piece
        boundaries.append(boundaries[-1] + steps)
    return np.concatenate(grid), boundaries


# Evaluates a parametric curve: (t, derivative order 0, 1 or 2) -> array (len(t), 2).
CurveFunction = Callable[[FloatArray, int], FloatArray]


def sample_parametric(
    curve: CurveFunction, knots: Sequence[float]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Resample a smooth parametric curve ``curve(t)`` at uniform arc length within each knot interval.

    Arc length is not closed-form for most curves: on each interval ``[knots[i], knots[i+1]]`` the
    speed ``|r'(t)|`` is evaluated on a grid ~20x finer than the final table and integrated by
    the cumulative trapezoid rule (error ~ h^2, i.e. far below 1e-6 m); ``t`` at the wanted arc
    lengths comes from inverting that integral by linear interpolation. Position, heading and
    curvature ``(x'y'' - y'x'') / |r'|^3`` are then evaluated analytically at those ``t``.

    Returns (s, x, y, heading, curvature) arrays, heading unwrapped; every knot is a sample.
    """
    pieces_t: list[FloatArray] = []
    lengths: list[float] = []
    for t0, t1 in itertools.pairwise(knots):
        # A coarse pass sizes the fine grid to the piece's length.
        coarse = np.linspace(t0, t1, 65)
        estimate = float(np.trapezoid(np.linalg.norm(curve(coarse, 1), axis=1), coarse))
        dense_t = np.linspace(t0, t1, _DENSE_FACTOR * max(1, math.ceil(1.05 * estimate / MAX_SPACING)) + 1)
        speed = np.linalg.norm(curve(dense_t, 1), axis=1)
        dense_s = np.concatenate(([0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(dense_t))))
        pieces_t.append(np.stack((dense_s, dense_t)))
        lengths.append(float(dense_s[-1]))
    s, boundaries = uniform_arc_grid(lengths)
    t = np.empty_like(s)
    t[0] = knots[0]
    for i, (dense, start, stop) in enumerate(zip(pieces_t, boundaries[:-1], boundaries[1:], strict=True)):
        local = s[start + 1 : stop + 1] - s[start]
        t[start + 1 : stop + 1] = np.interp(local, dense[0], dense[1])
        t[stop] = knots[i + 1]  # exact knot, not an interpolation of it
    r, r1, r2 = curve(t, 0), curve(t, 1), curve(t, 2)
    speed = np.linalg.norm(r1, axis=1)
    if np.min(speed) <= 1e-12:
        raise ValueError("curve has a cusp (zero speed): its heading is undefined there")
    heading = np.unwrap(np.arctan2(r1[:, 1], r1[:, 0]))
    curvature = (r1[:, 0] * r2[:, 1] - r1[:, 1] * r2[:, 0]) / speed**3
    return s, r[:, 0], r[:, 1], heading, curvature
