"""Reference trajectories: a pose x_r(t), y_r(t), phi_r(t) with its feedforward u_r(t), c_r(t).

A reference is built from its feedforward, a speed profile u_r(t) [m/s] and a curvature profile
c_r(t) [1/m], integrated through the equivalent-curvature kinematics of O, (16)-(21) for the
robot's centre: x' = u cos(phi), y' = u sin(phi), phi' = u c (exactly, arc by arc, at
``SAMPLE_SECONDS``). So every reference is one the robot can drive: |c_r| <= c_max, |u_r| <= u_max,
and c_r and u_r change no faster than :data:`MAX_CURVATURE_RATE` and :data:`MAX_ACCELERATION`
(the frame bends through its wheel loops, the thesis's extension gains k_u = 0.75 1/s and
k_c = 0.25 1/s set how fast it follows). :func:`make_reference` makes the named shapes, and
:class:`Reference` checks a user's own profile against the same limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

SAMPLE_SECONDS = 0.01  # [s] spacing of a reference's samples (the env interpolates between them)
MAX_ACCELERATION = 0.1  # [m/s^2] the fastest change of u_r a reference may ask
MAX_CURVATURE_RATE = 0.5  # [1/(m s)] the fastest change of c_r a reference may ask
MAX_DURATION = 600.0  # [s] the longest reference the env takes
DEFAULT_SPEED = 0.15  # [m/s]
SHAPES = ("line", "circle", "figure_eight", "random")
#: table columns (:meth:`Reference.table`)
COLUMNS = ("t", "x", "y", "phi", "u", "c")
_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class Reference:
    """A reference sampled every :data:`SAMPLE_SECONDS` from t = 0, starting at (x0, y0, phi0).

    Args:
        u: ``(T,)`` feedforward speed u_r [m/s] at t = k * SAMPLE_SECONDS.
        c: ``(T,)`` feedforward curvature c_r [1/m].
        start: the reference's pose at t = 0 (x [m], y [m], phi [rad]).
        name: what it is ("circle", "random", ...).

    The pose follows by integration (each sample interval an arc of constant u and c). Bad
    profiles (non-finite, shorter than two samples, longer than :data:`MAX_DURATION`, or changing
    faster than the rate limits) raise ``ValueError`` naming the limit; the robot's own bounds
    (c_max, u_max) are checked by :meth:`check_drivable`, which the env calls.
    """

    u: FloatArray
    c: FloatArray
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    name: str = "reference"

    def __post_init__(self) -> None:
        u = np.asarray(self.u, dtype=np.float64).copy()
        c = np.asarray(self.c, dtype=np.float64).copy()
        if u.ndim != 1 or u.shape != c.shape or u.size < 2:
            raise ValueError(f"a reference needs u and c of one shape (T,), T >= 2; got {u.shape} and {c.shape}")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(c))):
            raise ValueError("a reference's u and c must be finite")
        duration = (u.size - 1) * SAMPLE_SECONDS
        if duration > MAX_DURATION + _TOLERANCE:
            raise ValueError(f"a reference must last at most {MAX_DURATION:g} s, got {duration:g} s")
        start = tuple(float(v) for v in self.start)
        if len(start) != 3 or not all(math.isfinite(v) for v in start):
            raise ValueError(
                f"a reference's start must be three finite numbers (x [m], y [m], phi [rad]), got {self.start!r}"
            )
        limits = ((u, MAX_ACCELERATION, "speed u_r", "m/s^2"), (c, MAX_CURVATURE_RATE, "curvature c_r", "1/(m s)"))
        for values, limit, what, unit in limits:
            rate = float(np.max(np.abs(np.diff(values)))) / SAMPLE_SECONDS
            if rate > limit * (1.0 + 1e-6) + _TOLERANCE:
                raise ValueError(
                    f"the reference's {what} changes at {rate:.4g} {unit}; it may change at most {limit:g} {unit}"
                )
        u.flags.writeable = False
        c.flags.writeable = False
        object.__setattr__(self, "u", u)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "start", start)
        poses = _integrate(u, c, start)
        table = np.column_stack([np.arange(u.size, dtype=np.float64) * SAMPLE_SECONDS, poses, u, c])
        poses.flags.writeable = False
        table.flags.writeable = False
        object.__setattr__(self, "_poses", poses)
        object.__setattr__(self, "_table", table)

    @property
    def duration(self) -> float:
        """[s] from its first sample to its last."""
        return (self.u.size - 1) * SAMPLE_SECONDS

    @property
    def t(self) -> FloatArray:
        """[s] the sample times."""
        return self.table()[:, 0]

    @property
    def poses(self) -> FloatArray:
        """``(T, 3)`` reference poses (x [m], y [m], phi [rad], unwrapped)."""
        poses: FloatArray = self._poses  # type: ignore[attr-defined]
        return poses

    def table(self) -> FloatArray:
        """``(T, 6)`` rows (t [s], x [m], y [m], phi [rad], u [m/s], c [1/m]), as the env's kernel reads them."""
        table: FloatArray = self._table  # type: ignore[attr-defined]
        return table

    def pose_at(self, t: float) -> FloatArray:
        """The reference pose at time ``t`` [s] (linear between samples, held after the end)."""
        row = _interpolate_row(self.table(), t)
        return row[1:4]

    def check_drivable(self, c_max: float, u_max: float) -> None:
        """Raise ``ValueError`` when |c_r| exceeds ``c_max`` [1/m] or |u_r| exceeds ``u_max`` [m/s]."""
        worst_c, worst_u = float(np.max(np.abs(self.c))), float(np.max(np.abs(self.u)))
        if worst_c > c_max + _TOLERANCE:
            raise ValueError(
                f"the reference's |c_r| reaches {worst_c:.4g} 1/m; the robot bends to at most c_max = {c_max:.4g} 1/m"
            )
        if worst_u > u_max + _TOLERANCE:
            raise ValueError(f"the reference's |u_r| reaches {worst_u:.4g} m/s; the env's u_max is {u_max:.4g} m/s")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able description that :func:`make_reference` turns back into this reference."""
        return {
            "type": "profile",
            "name": self.name,
            "start": list(self.start),
            "u": self.u.tolist(),
            "c": self.c.tolist(),
        }


def _integrate(u: FloatArray, c: FloatArray, start: tuple[float, float, float]) -> FloatArray:
    """Poses of O driving each sample interval as an arc at the interval's mean u and c (exact for arcs)."""
    poses = np.empty((u.size, 3))
    x, y, phi = start
    poses[0] = start
    for k in range(u.size - 1):
        speed, curvature = 0.5 * (u[k] + u[k + 1]), 0.5 * (c[k] + c[k + 1])
        ds = speed * SAMPLE_SECONDS
        turn = curvature * ds
        if abs(turn) < 1e-9:  # a straight step (the arc's limit), without 0/0
            x += ds * math.cos(phi + 0.5 * turn)
            y += ds * math.sin(phi + 0.5 * turn)
        else:
            x += (math.sin(phi + turn) - math.sin(phi)) / curvature
            y += (math.cos(phi) - math.cos(phi + turn)) / curvature
        phi += turn
        poses[k + 1] = (x, y, phi)
    return poses


def _interpolate_row(table: FloatArray, t: float) -> FloatArray:
    position = min(max(t / SAMPLE_SECONDS, 0.0), table.shape[0] - 1.0)
    k = min(int(position), table.shape[0] - 2)
    frac = position - k
    row: FloatArray = table[k] + frac * (table[k + 1] - table[k])
    return row


def ramp(target: float, rate: float, start: float = 0.0) -> FloatArray:
    """Samples going from ``start`` to ``target`` at ``rate`` per second (at least the end sample)."""
    steps = max(1, math.ceil(abs(target - start) / (rate * SAMPLE_SECONDS)))
    return np.linspace(start, target, steps + 1)[1:]


def _profile(segments: list[tuple[FloatArray, FloatArray]]) -> tuple[FloatArray, FloatArray]:
    u = np.concatenate([[0.0], *(s[0] for s in segments)])
    c = np.concatenate([[0.0], *(s[1] for s in segments)])
    return u, c


def _hold(u: float, c: float, seconds: float) -> tuple[FloatArray, FloatArray]:
    n = max(1, round(seconds / SAMPLE_SECONDS))
    return np.full(n, u), np.full(n, c)


def _together(u_from: float, u_to: float, c_from: float, c_to: float) -> tuple[FloatArray, FloatArray]:
    """u and c ramped at their limits at once, the shorter ramp held at its end."""
    u = ramp(u_to, MAX_ACCELERATION, u_from)
    c = ramp(c_to, MAX_CURVATURE_RATE, c_from)
    n = max(u.size, c.size)
    return np.pad(u, (0, n - u.size), mode="edge"), np.pad(c, (0, n - c.size), mode="edge")


def line_reference(speed: float = DEFAULT_SPEED, duration: float = 20.0) -> Reference:
    """Straight along x: u_r ramps to ``speed`` [m/s] at the acceleration limit and holds; ``duration`` [s] in all."""
    rise = _together(0.0, speed, 0.0, 0.0)
    hold = _hold(speed, 0.0, duration - rise[0].size * SAMPLE_SECONDS)
    return Reference(*_profile([rise, hold]), name="line")


def circle_reference(speed: float = DEFAULT_SPEED, radius: float = 1.0, laps: float = 1.0) -> Reference:
    """From rest into a left circle of ``radius`` [m] at ``speed`` [m/s], held for ``laps`` turns of heading."""
    rise = _together(0.0, speed, 0.0, 1.0 / radius)
    turned = float(np.sum(0.5 * (rise[0][1:] + rise[0][:-1]) * 0.5 * (rise[1][1:] + rise[1][:-1]))) * SAMPLE_SECONDS
    hold = _hold(speed, 1.0 / radius, max(laps * math.tau - turned, 0.0) * radius / speed)
    return Reference(*_profile([rise, hold]), name="circle")


def figure_eight_reference(speed: float = DEFAULT_SPEED, radius: float = 1.0) -> Reference:
    """One lap left on a circle of ``radius`` [m], then one lap right on its mirror: a figure eight at ``speed`` [m/s].

    The curvature turns from +1/radius to -1/radius at the rate limit, so the two loops meet in
    a short S-bend rather than a kink.
    """
    c = 1.0 / radius
    rise = _together(0.0, speed, 0.0, c)
    lap = _hold(speed, c, math.tau * radius / speed - rise[0].size * SAMPLE_SECONDS)
    switch = _together(speed, speed, c, -c)
    back = _hold(speed, -c, math.tau * radius / speed - switch[0].size * SAMPLE_SECONDS / 2.0)
    return Reference(*_profile([rise, lap, switch, back]), name="figure_eight")


def random_reference(
    rng: np.random.Generator, c_max: float, u_max: float, duration: float = 30.0, speed: float = DEFAULT_SPEED
) -> Reference:
    """A smooth random drive of ``duration`` [s]: c_r a sum of three sines within 0.6 c_max, u_r around ``speed``.

    The frequencies are drawn low enough that neither profile breaks its rate limit; the speed
    stays within [0.05, min(0.8 u_max, 2 speed)] m/s.
    """
    t = np.arange(round(duration / SAMPLE_SECONDS) + 1) * SAMPLE_SECONDS
    c_peak = 0.6 * c_max
    amplitudes = rng.dirichlet(np.ones(3)) * c_peak * rng.uniform(0.5, 1.0)
    # the sum of a_i * w_i bounds the rate: keep it under the curvature-rate limit
    omegas = rng.uniform(0.1, 0.6, 3)
    omegas *= min(1.0, 0.45 * MAX_CURVATURE_RATE / float(np.sum(amplitudes * omegas)))
    phases = rng.uniform(0.0, math.tau, 3)
    curvature = np.sum(amplitudes[:, None] * np.sin(omegas[:, None] * t + phases[:, None]), axis=0)
    top = min(0.8 * u_max, 2.0 * speed)
    swing = min(speed - 0.05, top - speed, 0.05)
    omega_u = min(0.3, 0.45 * MAX_ACCELERATION / max(swing, 1e-6))
    velocity = speed + swing * np.sin(omega_u * t + rng.uniform(0.0, math.tau))
    # start at rest and straight, blending in: the smoothstep's slope peaks at 1.5 / T, and half of
    # each rate limit is left for the blend (the sines take the other half)
    seconds = max(
        1.5 * float(np.max(velocity)) / (0.5 * MAX_ACCELERATION),
        1.5 * float(np.max(np.abs(curvature))) / (0.5 * MAX_CURVATURE_RATE),
        1.0,
    )
    blend = np.minimum(1.0, t / seconds)
    shape = blend * blend * (3.0 - 2.0 * blend)
    return Reference(velocity * shape, curvature * shape, name="random")


def make_reference(
    spec: Any, rng: np.random.Generator | None = None, c_max: float = 2.91, u_max: float = 0.3
) -> Reference:
    """A reference from a name (:data:`SHAPES`), a dict (``{"type": "circle", "radius": 1.5, "speed": 0.1}``,
    ``{"type": "random", "duration": 20}``, ``{"type": "profile", "u": [...], "c": [...]}``) or a :class:`Reference`.

    ``rng`` draws a random reference; ``c_max`` [1/m] and ``u_max`` [m/s] bound it. An unknown
    name or key raises ``ValueError`` naming what is allowed.
    """
    if isinstance(spec, Reference):
        return spec
    options: dict[str, Any]
    if isinstance(spec, str):
        kind, options = spec, {}
    elif isinstance(spec, dict) and isinstance(spec.get("type"), str):
        options = {k: v for k, v in spec.items() if k != "type"}
        kind = spec["type"]
    else:
        raise ValueError(f"reference must be one of {list(SHAPES)}, a dict with a 'type' or a Reference, got {spec!r}")
    makers: dict[str, Any] = {
        "line": line_reference,
        "circle": circle_reference,
        "figure_eight": figure_eight_reference,
        "random": lambda **kw: random_reference(
            rng if rng is not None else np.random.default_rng(), c_max, u_max, **kw
        ),
        "profile": lambda **kw: Reference(
            np.asarray(kw["u"], dtype=np.float64),
            np.asarray(kw["c"], dtype=np.float64),
            tuple(kw.get("start", (0.0, 0.0, 0.0))),
            str(kw.get("name", "profile")),
        ),
    }
    allowed = {
        "line": ("speed", "duration"),
        "circle": ("speed", "radius", "laps"),
        "figure_eight": ("speed", "radius"),
        "random": ("duration", "speed"),
        "profile": ("u", "c", "start", "name"),
    }
    if kind not in makers:
        raise ValueError(f"unknown reference type {kind!r}; types: {[*SHAPES, 'profile']}")
    unknown = sorted(set(options) - set(allowed[kind]))
    if unknown:
        raise ValueError(f"unknown {kind!r} reference option(s) {unknown}; allowed: {list(allowed[kind])}")
    for key in ("speed", "radius", "duration", "laps"):
        if key in options:
            value = options[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"reference option {key!r} must be a number > 0, got {value!r}")
            options[key] = float(value)
    if kind == "profile" and not ("u" in options and "c" in options):
        raise ValueError("a 'profile' reference needs 'u' and 'c' (speed [m/s] and curvature [1/m] every 0.01 s)")
    reference: Reference = makers[kind](**options)
    return reference
