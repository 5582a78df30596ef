"""The physical limit of a parking scenario: the shortest bounded-curvature path and its time.

The robot's equivalent-curvature model (x' = u cos phi, y' = u sin phi, phi' = u c, |c| <= c_max,
|u| <= u_max; thesis (16)-(18)) is a car of minimum turning radius ``r = 1 / c_max``. Whatever a
controller does, O travels at least the shortest such path from the start pose to the goal pose:

* ``"forward"`` class (cusp-free, the thesis's condition 2, u >= 0): the Dubins path;
* ``"reversing"`` class (u of either sign): the Reeds-Shepp path.

Both come from OMPL's ``DubinsStateSpace`` and ``ReedsSheppStateSpace`` (a maintained
implementation; the tests check them against ``rsplan`` and closed-form cases). Since
``|u| <= u_max``, the episode cannot end before ``length / u_max`` [s]: the minimum time.

The fair time limit of a scenario is :data:`TIME_FACTOR` times the minimum time plus
:data:`SETTLING_ALLOWANCE_S`: a correct law that is three times slower than the limit along the
way, and then settles into the 2 cm / 1 cm/s / 10 deg tolerance, still counts as a success.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

MOTION_CLASSES = ("forward", "reversing")
#: the fair limit is this many times the minimum time ...
TIME_FACTOR = 3.0
#: ... plus this allowance [s]: the thesis law's final approach e' = -k1 e (k1 = 0.3 1/s) takes
#: ln(10 cm / 5 mm) / 0.3 = 10 s from 10 cm to its stop, and the wheel loops need ~1 s to start.
SETTLING_ALLOWANCE_S = 15.0


def check_motion_class(motion_class: str) -> str:
    """``motion_class`` if it is "forward" or "reversing", else ``ValueError``."""
    if motion_class not in MOTION_CLASSES:
        raise ValueError(f"motion_class must be one of {MOTION_CLASSES}, got {motion_class!r}")
    return motion_class


def _pose(name: str, pose: Any) -> tuple[float, float, float]:
    values = np.asarray(pose, dtype=np.float64).reshape(-1)
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise ValueError(f"{name} must be three finite numbers (x [m], y [m], phi [rad]), got {pose!r}")
    return float(values[0]), float(values[1]), float(values[2])


def _radius(radius: float) -> float:
    if isinstance(radius, bool) or not isinstance(radius, int | float) or not (0.0 < radius < math.inf):
        raise ValueError(f"radius must be a finite number > 0 [m], got {radius!r}")
    return float(radius)


def _space(motion_class: str, radius: float) -> Any:
    try:
        import ompl.base as ob
    except ImportError as exc:  # an optional extra
        raise ImportError("the bounds need OMPL: pip install 'cfr-gym[plan]'") from exc
    if check_motion_class(motion_class) == "forward":
        return ob.DubinsStateSpace(_radius(radius))
    return ob.ReedsSheppStateSpace(_radius(radius))


def _state(space: Any, pose: tuple[float, float, float]) -> Any:
    state = space.allocState()
    state.setX(pose[0])
    state.setY(pose[1])
    state.setYaw(pose[2])
    return state


def shortest_length(start: Any, goal: Any, radius: float, motion_class: str) -> float:
    """[m] length of the shortest path of turning radius ``radius`` [m] from ``start`` to ``goal``.

    ``start``, ``goal``: (x [m], y [m], phi [rad]). ``motion_class``: "forward" (Dubins) or
    "reversing" (Reeds-Shepp).
    """
    space = _space(motion_class, radius)
    return float(space.distance(_state(space, _pose("start", start)), _state(space, _pose("goal", goal))))


@dataclass(frozen=True)
class SampledPath:
    """A shortest path sampled along its length.

    Attributes:
        poses: ``(N, 3)`` poses (x [m], y [m], phi [rad]) of O along the path.
        direction: ``(N,)`` +1 where O drives forward to reach the next sample, -1 in reverse (the
            last entry repeats the one before).
        arc: ``(N,)`` [m] distance travelled from the start to each sample.
    """

    poses: FloatArray
    direction: FloatArray
    arc: FloatArray

    @property
    def cusps(self) -> int:
        """Number of changes of direction (0 for a Dubins path)."""
        return int(np.count_nonzero(np.diff(self.direction) != 0))


def sample_path(start: Any, goal: Any, radius: float, motion_class: str, spacing: float = 0.01) -> SampledPath:
    """The shortest path of ``shortest_length`` sampled every ``spacing`` [m] or less (OMPL's interpolation)."""
    if not (isinstance(spacing, int | float) and 0.0 < spacing < math.inf):
        raise ValueError(f"spacing must be a finite number > 0 [m], got {spacing!r}")
    space = _space(motion_class, radius)
    a, b = _state(space, _pose("start", start)), _state(space, _pose("goal", goal))
    length = float(space.distance(a, b))
    count = max(2, math.ceil(length / spacing) + 1)
    out = space.allocState()
    poses = np.empty((count, 3))
    for k, t in enumerate(np.linspace(0.0, 1.0, count)):
        space.interpolate(a, b, float(t), out)
        poses[k] = (out.getX(), out.getY(), out.getYaw())
    step = np.diff(poses[:, :2], axis=0)
    along = step[:, 0] * np.cos(poses[:-1, 2]) + step[:, 1] * np.sin(poses[:-1, 2])
    direction = np.where(along < 0.0, -1.0, 1.0)
    direction = np.append(direction, direction[-1])
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(step[:, 0], step[:, 1]))])
    return SampledPath(poses, direction, arc)


@dataclass(frozen=True)
class ParkingBound:
    """The limit of one parking scenario for one motion class.

    Attributes:
        motion_class: "forward" or "reversing".
        radius: [m] the turning radius 1 / c_max.
        u_max: [m/s] the speed bound.
        length: [m] the shortest path's length.
        time: [s] the minimum time ``length / u_max``.
        time_limit: [s] the fair episode limit ``TIME_FACTOR * time + SETTLING_ALLOWANCE_S``.
    """

    motion_class: str
    radius: float
    u_max: float
    length: float
    time: float
    time_limit: float


def fair_time_limit(minimum_time: float) -> float:
    """[s] the fair episode time limit for a scenario whose minimum time is ``minimum_time`` [s]."""
    if not (isinstance(minimum_time, int | float) and 0.0 <= minimum_time < math.inf):
        raise ValueError(f"minimum_time must be a finite number >= 0 [s], got {minimum_time!r}")
    return TIME_FACTOR * float(minimum_time) + SETTLING_ALLOWANCE_S


def parking_bound(start: Any, goal: Any, u_max: float, c_max: float, motion_class: str) -> ParkingBound:
    """The bound of parking from ``start`` to ``goal`` with speed bound ``u_max`` [m/s], curvature ``c_max`` [1/m]."""
    for name, value in (("u_max", u_max), ("c_max", c_max)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not (0.0 < value < math.inf):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    radius = 1.0 / float(c_max)
    length = shortest_length(start, goal, radius, motion_class)
    time = length / float(u_max)
    return ParkingBound(motion_class, radius, float(u_max), length, time, fair_time_limit(time))


def env_parking_bound(env: Any, start: Any, goal: Any, motion_class: str) -> ParkingBound:
    """:func:`parking_bound` with ``u_max`` and ``c_max`` from the env's published ``action_scaling``."""
    scaling = env.unwrapped.action_scaling if hasattr(env, "unwrapped") else env.action_scaling
    return parking_bound(start, goal, scaling.u_max, scaling.c_max, motion_class)
