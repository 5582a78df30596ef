"""CFRTrajectoryTrack-v1: be where a time-parameterised reference pose is, knowing only the encoders."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numba as nb
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from cfr_gym.envs import kernel_tools
from cfr_gym.envs.config import check_weights, from_mapping, real_number
from cfr_gym.envs.env_base import (
    CFRBaseEnv,
    CFRBaseVectorEnv,
    Task,
    check_num_envs,
    document_cost,
    env_arguments,
    episode_item,
    requested_start,
)
from cfr_gym.envs.kernel_tools import action_change, rows_of, weigh_terms
from cfr_gym.envs.observations import ObsEntry, document_observation, with_action
from cfr_gym.envs.robot_batch import RobotBatch
from cfr_gym.model import angles
from cfr_gym.model.angles import wrap_angle_compiled as wrap_angle
from cfr_gym.sim import readers
from cfr_gym.tasks.trajectory import TASK
from cfr_gym.tasks.trajectory.references import COLUMNS, SAMPLE_SECONDS, Reference, make_reference

FloatArray = NDArray[np.float64]

#: [s] ahead of now, the reference positions the observation previews
PREVIEW_SECONDS = (0.5, 1.0, 1.5, 2.0)

ENTRIES = (
    ObsEntry(
        "along_error",
        "reference position ahead of the robot, in its frame (clipped to the bound)",
        "m",
        "±(lateral_limit + 1)",
    ),
    ObsEntry(
        "cross_error",
        "reference position to the robot's left, in its frame (clipped to the bound)",
        "m",
        "±(lateral_limit + 1)",
    ),
    ObsEntry("sin_heading_error", "sin(phi - phi_r)", "-", "[-1, 1]"),
    ObsEntry("cos_heading_error", "cos(phi - phi_r)", "-", "[-1, 1]"),
    ObsEntry("reference_speed", "feedforward speed u_r(t)", "m/s", "±u_max"),
    ObsEntry("reference_curvature", "feedforward curvature c_r(t)", "1/m", "±c_max"),
    ObsEntry(
        "preview",
        "reference positions 0.5, 1.0, 1.5, 2.0 s ahead, (x, y) in the robot frame (clipped)",
        "m",
        "±(lateral_limit + 1 + 2 u_max)",
        8,
    ),
    ObsEntry("speed", "measured speed u", "m/s", "±1.095"),
    ObsEntry("curvature", "measured curvature c", "1/m", "±5.79"),
)


def trajectory_layout(action_dim: int = 2) -> Any:
    """CFRTrajectoryTrack-v1's observation."""
    return with_action(ENTRIES, "trajectory", action_dim)


TERMS = ("tracking", "heading", "speed", "traction", "smoothness", "failure")
#: the kernel's settings vector, by name
SETTINGS = ("u_max", "lateral_limit", "tracking_scale", "success_tolerance", "observation_bound", "preview_bound")
#: the kernel's error columns, by name (the info keys of the same names)
ERRORS = ("position", "heading", "along", "cross", "ref_x", "ref_y", "ref_phi", "ref_u", "ref_c", "odometry")

_T = {name: k for k, name in enumerate(TERMS)}
_S = {name: k for k, name in enumerate(SETTINGS)}
_E = {name: k for k, name in enumerate(ERRORS)}
_C = {name: k for k, name in enumerate(COLUMNS)}
# compile-time constants for numba, each from its name
T_TRACKING, T_HEADING, T_SPEED, T_TRACTION, T_SMOOTH, T_FAILURE = (_T[n] for n in TERMS)
S_U_MAX, S_LIMIT, S_SCALE, S_TOLERANCE, S_BOUND, S_PREVIEW_BOUND = (_S[n] for n in SETTINGS)
E_POS, E_HEAD, E_ALONG, E_CROSS, E_RX, E_RY, E_RPHI, E_RU, E_RC, E_ODO = (_E[n] for n in ERRORS)
C_T, C_X, C_Y, C_PHI, C_U, C_C = (_C[n] for n in COLUMNS)
_OBS = trajectory_layout()
O_ALONG, O_CROSS, O_SIN, O_COS = (
    _OBS.index(n) for n in ("along_error", "cross_error", "sin_heading_error", "cos_heading_error")
)
O_UR, O_CR, O_PREVIEW = (_OBS.index(n) for n in ("reference_speed", "reference_curvature", "preview"))
O_U, O_C, O_ACTION = (_OBS.index(n) for n in ("speed", "curvature", "previous_action"))


@nb.njit(inline="always")
def _sample(table: FloatArray, size: int, t: float, column: int) -> float:
    """Column ``column`` of the reference table at time ``t`` [s], linear between samples, held after the end."""
    position = min(max(t / SAMPLE_SECONDS, 0.0), size - 1.0)
    k = min(int(position), size - 2)
    frac = position - k
    return table[k, column] + frac * (table[k + 1, column] - table[k, column])


@nb.njit(inline="always")
def _clip(value: float, bound: float) -> float:
    return min(max(value, -bound), bound)


@nb.njit(cache=True)
def _trajectory_kernel(
    state: FloatArray,
    tables: FloatArray,
    sizes: NDArray[np.int64],
    durations: FloatArray,
    actions: FloatArray,
    previous_actions: FloatArray,
    observe_true: bool,
    settings: FloatArray,
    weights: FloatArray,
    preview: FloatArray,
    rows: NDArray[np.bool_],
    obs: NDArray[np.float32],
    terms: FloatArray,
    reward: FloatArray,
    success: NDArray[np.bool_],
    failure: NDArray[np.bool_],
    finished: NDArray[np.bool_],
    errors: FloatArray,
) -> None:
    """Tracking errors, observation, reward terms and episode ends of the robots where ``rows`` is True."""
    bound, preview_bound = settings[S_BOUND], settings[S_PREVIEW_BOUND]
    for i in range(state.shape[0]):
        if not rows[i]:
            continue
        st, table, size = state[i], tables[i], sizes[i]
        t = readers.elapsed_time(st)
        xr, yr = _sample(table, size, t, C_X), _sample(table, size, t, C_Y)
        phir, ur, cr = _sample(table, size, t, C_PHI), _sample(table, size, t, C_U), _sample(table, size, t, C_C)
        # what the agent sees: the reference relative to the odometry pose (or the truth, if asked)
        ox, oy, ophi = readers.sensed_pose(st, observe_true)
        co, so = math.cos(ophi), math.sin(ophi)
        obs[i, O_ALONG] = _clip(co * (xr - ox) + so * (yr - oy), bound)
        obs[i, O_CROSS] = _clip(-so * (xr - ox) + co * (yr - oy), bound)
        seen_heading = wrap_angle(ophi - phir)
        obs[i, O_SIN] = math.sin(seen_heading)
        obs[i, O_COS] = math.cos(seen_heading)
        obs[i, O_UR] = ur
        obs[i, O_CR] = cr
        for k in range(preview.shape[0]):
            px, py = _sample(table, size, t + preview[k], C_X), _sample(table, size, t + preview[k], C_Y)
            obs[i, O_PREVIEW + 2 * k] = _clip(co * (px - ox) + so * (py - oy), preview_bound)
            obs[i, O_PREVIEW + 2 * k + 1] = _clip(-so * (px - ox) + co * (py - oy), preview_bound)
        u_seen = readers.measured_speed(st)
        obs[i, O_U] = u_seen
        obs[i, O_C] = readers.measured_curvature(st)
        for j in range(actions.shape[1]):
            obs[i, O_ACTION + j] = actions[i, j]
        # how it really went: the true pose against the reference
        x, y, phi = readers.true_pose(st)
        c, s = math.cos(phir), math.sin(phir)
        along = c * (xr - x) + s * (yr - y)
        cross = -s * (xr - x) + c * (yr - y)
        distance = math.hypot(xr - x, yr - y)
        heading_error = wrap_angle(phi - phir)
        errors[i, E_POS] = distance
        errors[i, E_HEAD] = heading_error
        errors[i, E_ALONG] = along
        errors[i, E_CROSS] = cross
        errors[i, E_RX] = xr
        errors[i, E_RY] = yr
        errors[i, E_RPHI] = phir
        errors[i, E_RU] = ur
        errors[i, E_RC] = cr
        errors[i, E_ODO] = readers.odometry_error(st)
        lost = distance > settings[S_LIMIT]
        done = t >= durations[i] - 1e-9
        failure[i] = lost
        finished[i] = done and not lost
        success[i] = done and not lost and distance <= settings[S_TOLERANCE]
        terms[i, T_TRACKING] = math.exp(-distance / settings[S_SCALE])
        terms[i, T_HEADING] = -abs(heading_error) / math.pi
        terms[i, T_SPEED] = -abs(u_seen - ur) / settings[S_U_MAX]
        terms[i, T_TRACTION] = -readers.peak_traction(st)
        terms[i, T_SMOOTH] = -action_change(actions, previous_actions, i)
        terms[i, T_FAILURE] = -1.0 if lost else 0.0
        reward[i] = weigh_terms(terms, weights, i)


@dataclass(frozen=True)
class TrajectoryRewardWeights:
    """Weights of the tracking reward terms (each term is documented in ``CFRTrajectoryTrackEnv``)."""

    tracking: float = 0.1
    heading: float = 0.02
    speed: float = 0.02
    traction: float = 0.005
    smoothness: float = 0.005
    failure: float = 10.0

    def __post_init__(self) -> None:
        check_weights(self)


@dataclass(frozen=True)
class TrajectorySettings:
    """Task settings of CFRTrajectoryTrack-v1 (the env's keyword arguments of the same names).

    Attributes:
        reference: the reference (a name, a dict or a ``Reference``; see :func:`make_reference`).
        lateral_limit: [m] true distance from the reference position that ends the episode in failure.
        success_tolerance: [m] the largest distance at the reference's end that counts as tracked.
        start_lateral: [m] the largest sideways offset of a drawn start from the reference's start.
        start_heading: [rad] the largest heading offset of a drawn start.
        tracking_scale: [m] the distance at which the tracking term has fallen to 1/e.
    """

    reference: Any = "circle"
    lateral_limit: float = 0.5
    success_tolerance: float = 0.05
    start_lateral: float = 0.1
    start_heading: float = 0.2
    tracking_scale: float = 0.05

    def __post_init__(self) -> None:
        positive = {"lateral_limit": (0.0, 10.0), "success_tolerance": (0.0, 10.0), "tracking_scale": (0.0, 10.0)}
        for name, (low, high) in positive.items():
            value = real_number(getattr(self, name), name)
            if not low < value <= high:
                raise ValueError(f"{name} must lie in ({low:g}, {high:g}] m, got {value!r}")
            object.__setattr__(self, name, value)
        for name, high in (("start_lateral", self.lateral_limit), ("start_heading", math.pi)):
            value = real_number(getattr(self, name), name)
            if not 0.0 <= value < high:
                raise ValueError(f"{name} must lie in [0, {high:g}), got {value!r}")
            object.__setattr__(self, name, value)
        if self.success_tolerance >= self.lateral_limit:
            raise ValueError(
                f"success_tolerance ({self.success_tolerance:g} m) must be below "
                f"lateral_limit ({self.lateral_limit:g} m)"
            )

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The env keyword arguments that are task settings."""
        return tuple(f.name for f in fields(cls))


def is_random_reference(reference: Any) -> bool:
    """True for a reference drawn anew at every reset: ``"random"`` or ``{"type": "random", ...}``."""
    if isinstance(reference, str):
        return reference == "random"
    return isinstance(reference, dict) and reference.get("type") == "random"


class TrajectoryTask(Task):
    """Trajectory tracking, batch-first: references, starts, observation, reward (see ``CFRTrajectoryTrackEnv``)."""

    terms = TERMS

    def __init__(self, batch: RobotBatch, settings: TrajectorySettings, weights: TrajectoryRewardWeights) -> None:
        self.batch = batch
        self.settings = settings
        self.weights = weights
        n = batch.num_envs
        self.layout = trajectory_layout(batch.scaling.action_dim)
        self.obs_dim = self.layout.size
        frame = batch.robot.frame
        self.random_references = is_random_reference(settings.reference)
        self._spec = settings.reference
        bound = settings.lateral_limit + 1.0
        values = {
            "u_max": batch.scaling.u_max,
            "lateral_limit": settings.lateral_limit,
            "tracking_scale": settings.tracking_scale,
            "success_tolerance": settings.success_tolerance,
            "observation_bound": bound,
            "preview_bound": bound + 2.0 * batch.scaling.u_max,
        }
        self._settings_vec = np.array([values[name] for name in SETTINGS])
        self._weights_vec = np.array([getattr(weights, t) for t in TERMS])
        self.preview = np.array(PREVIEW_SECONDS)
        self.fixed_reference: Reference | None = None
        self.references: list[Reference | None] = [None] * n
        self.tables = np.zeros((n, 2, len(COLUMNS)))
        self.sizes = np.full(n, 2, dtype=np.int64)
        self.durations = np.zeros(n)
        if not self.random_references:
            reference = make_reference(settings.reference, c_max=frame.c_max, u_max=batch.scaling.u_max)
            reference.check_drivable(frame.c_max, batch.scaling.u_max)
            self.fixed_reference = reference
            self._load(np.arange(n), reference)
        self.obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self.term_values = np.zeros((n, len(TERMS)))
        self.reward = np.zeros(n)
        self.success = np.zeros(n, dtype=bool)
        self.failure = np.zeros(n, dtype=bool)
        self.finished = np.zeros(n, dtype=bool)
        self.errors = np.zeros((n, len(ERRORS)))
        self._all_rows = np.ones(n, dtype=bool)

    def _load(self, index: int | NDArray[np.intp], reference: Reference) -> None:
        """Put ``reference`` in row(s) ``index`` of the tables the kernel reads (grown if it is the longest yet)."""
        table = reference.table()
        if table.shape[0] > self.tables.shape[1]:
            grown = np.zeros((self.tables.shape[0], table.shape[0], len(COLUMNS)))
            grown[:, : self.tables.shape[1]] = self.tables
            self.tables = grown
        self.tables[index, : table.shape[0]] = table
        self.sizes[index] = table.shape[0]
        self.durations[index] = reference.duration
        for i in np.atleast_1d(index):
            self.references[int(i)] = reference

    # ------------------------------------------------------------------ spaces
    def observation_space(self) -> spaces.Space:
        robot, u_max = self.batch.robot, self.batch.scaling.u_max
        c_bound = 2.0 * robot.frame.deflection_stop / (robot.frame.length * math.cos(robot.frame.deflection_stop))
        bound = float(self._settings_vec[S_BOUND])
        reach = float(self._settings_vec[S_PREVIEW_BOUND])
        return self.layout.box(
            {
                "along_error": (-bound, bound),
                "cross_error": (-bound, bound),
                "sin_heading_error": (-1.0, 1.0),
                "cos_heading_error": (-1.0, 1.0),
                "reference_speed": (-u_max, u_max),
                "reference_curvature": (-robot.frame.c_max, robot.frame.c_max),
                "preview": (-reach, reach),
                "speed": (-robot.max_speed, robot.max_speed),
                "curvature": (-c_bound, c_bound),
                "previous_action": (-1.0, 1.0),
            }
        )

    # ------------------------------------------------------------------- reset
    def reset_one(self, index: int, rng: np.random.Generator, options: dict[str, Any]) -> dict[str, Any]:
        """Start episode ``index`` (a new reference first, if random); returns its reset info."""
        frame, u_max = self.batch.robot.frame, self.batch.scaling.u_max
        reference: Reference | None
        if self.random_references:
            reference = make_reference(self._spec, rng=rng, c_max=frame.c_max, u_max=u_max)
            reference.check_drivable(frame.c_max, u_max)
            self._load(index, reference)
        reference = self.references[index]
        assert reference is not None
        x0, y0, phi0 = reference.start
        pose = requested_start(options)
        if pose is None:
            lateral = rng.uniform(-self.settings.start_lateral, self.settings.start_lateral)
            heading = rng.uniform(-self.settings.start_heading, self.settings.start_heading)
            pose = np.array([x0 - math.sin(phi0) * lateral, y0 + math.cos(phi0) * lateral, phi0 + heading])
        elif math.hypot(pose[0] - x0, pose[1] - y0) >= self.settings.lateral_limit:
            raise ValueError(
                f"start_pose must lie within lateral_limit = {self.settings.lateral_limit:g} m "
                "of the reference's start "
                f"({x0:g}, {y0:g}), got {math.hypot(pose[0] - x0, pose[1] - y0):.4g} m away"
            )
        self.batch.reset_robot(index, pose, rng)
        return {"start_pose": pose, "reference_duration": reference.duration}

    # -------------------------------------------------------------------- step
    def _run(self, actions: FloatArray, previous: FloatArray, rows: NDArray[np.bool_]) -> None:
        _trajectory_kernel(
            self.batch.state,
            self.tables,
            self.sizes,
            self.durations,
            actions,
            previous,
            self.batch.observe_true,
            self._settings_vec,
            self._weights_vec,
            self.preview,
            rows,
            self.obs,
            self.term_values,
            self.reward,
            self.success,
            self.failure,
            self.finished,
            self.errors,
        )

    def evaluate(self, actions: FloatArray) -> None:
        """Fill the observation, reward and episode-end arrays after a step."""
        self._run(actions, self.batch.previous_action, self._all_rows)

    def observe_reset(self, indices: NDArray[np.intp]) -> None:
        """Observations of freshly reset robots ``indices``; other rows untouched (the kernel's row mask)."""
        zeros = np.zeros_like(self.batch.previous_action)
        self._run(zeros, zeros, rows_of(indices, self.batch.num_envs))
        self.success[indices] = False
        self.failure[indices] = False
        self.finished[indices] = False

    def observations(self) -> NDArray[np.float32]:
        return self.obs.copy()

    def terminal(self) -> NDArray[np.bool_]:
        """Only a lost reference terminates; its end truncates (the observation carries no clock)."""
        return self.failure.copy()

    def truncated(self) -> NDArray[np.bool_]:
        return self.finished & ~self.failure

    def step_info(self) -> dict[str, Any]:
        e = self.errors
        return {
            "position_error": e[:, E_POS].copy(),
            "heading_error": e[:, E_HEAD].copy(),
            "along_error": e[:, E_ALONG].copy(),
            "cross_error": e[:, E_CROSS].copy(),
            "reference_pose": e[:, [E_RX, E_RY, E_RPHI]].copy(),
            "reference_speed": e[:, E_RU].copy(),
            "reference_curvature": e[:, E_RC].copy(),
            "odometry_error": e[:, E_ODO].copy(),
        }

    def render_extras(self, index: int) -> dict[str, Any]:
        reference = self.references[index]
        assert reference is not None
        poses = reference.poses
        half = max(2.0, float(max(np.ptp(poses[:, 0]), np.ptp(poses[:, 1]))) / 1.2 + 0.5)
        return {
            "path_xy": poses[:: max(1, poses.shape[0] // 800), :2].copy(),
            "reference_xy": (float(self.errors[index, E_RX]), float(self.errors[index, E_RY])),
            "view_half_width": half,
            "view_center": (
                0.5 * float(poses[:, 0].min() + poses[:, 0].max()),
                0.5 * float(poses[:, 1].min() + poses[:, 1].max()),
            ),
        }


def _build(num_envs: int, arguments: dict[str, Any]) -> tuple[RobotBatch, TrajectoryTask]:
    arguments = dict(arguments)
    weights = from_mapping(TrajectoryRewardWeights, arguments.pop("reward_weights"), "reward_weights")
    batch = RobotBatch.from_env_arguments(num_envs, arguments)
    settings = TrajectorySettings(**{name: arguments.pop(name) for name in TrajectorySettings.names()})
    if arguments:
        raise TypeError(f"unexpected keyword argument(s) {sorted(arguments)}")
    return batch, TrajectoryTask(batch, settings, weights)


class CFRTrajectoryTrackEnv(CFRBaseEnv):
    """Track a time-parameterised reference pose with the compliant-framed robot, knowing only its encoders.

    ## Description
    The robot of ``CFRParking-v1`` (two axles, a bending frame, ``|c| <= c_max`` = 2.91 1/m,
    motor wheel loops at 1 kHz, odometry from quantised encoders) must be where a reference pose
    x_r(t), y_r(t), phi_r(t) is at each instant, given the reference's feedforward speed u_r(t)
    and curvature c_r(t): the thesis's trajectory-tracking case, (45), judged by position rather
    than by the commands alone. References (``reference=``): ``"line"`` (20 s straight),
    ``"circle"`` (radius 1 m, one lap), ``"figure_eight"`` (a lap left, a lap right),
    ``"random"`` (a new seeded smooth 30 s drive at every reset), a dict (``{"type": "circle",
    "radius": 1.5, "speed": 0.1}``, ``{"type": "random", "duration": 20}``, ``{"type": "profile",
    "u": [...], "c": [...]}``: u_r and c_r every 0.01 s) or a
    ``cfr_gym.tasks.trajectory.references.Reference``. Every reference starts at rest, straight,
    and stays drivable: |c_r| <= c_max, |u_r| <= u_max, u_r changing at most 0.1 m/s^2 and c_r at
    most 0.5 1/(m s); the built-in shapes drive at 0.15 m/s.

    ## Action Space
    As ``CFRParking-v1``: ``Box(-1, 1, (2,))`` = (u / u_max, c / c_max), or four wheel speeds with
    ``action_mode="wheels"``; see ``env.unwrapped.action_scaling``.

    ## Observation Space
    ``Box(float32)`` from odometry (the true pose with ``observe_true_pose=True``):

    {observation_table}

    The episode's reference is ``env.unwrapped.episode_reference`` (the vector env:
    ``current_reference(i)``), with ``pose_at(t)`` and ``table()``.

    ## Rewards
    Named, weighted terms (``reward_weights``: a dict or ``TrajectoryRewardWeights``), each weighted
    value in ``info["reward/<term>"]``; errors from the true pose, e = distance to the reference:

    | term | value | default weight |
    |---|---|---|
    | tracking | exp(-e / tracking_scale), tracking_scale = 0.05 m: 1 on the reference | 0.1 |
    | heading | -abs(heading error) / pi | 0.02 |
    | speed | -abs(u - u_r) / u_max | 0.02 |
    | traction | -(peak traction usage of the step) | 0.005 |
    | smoothness | -mean squared change of the action | 0.005 |
    | failure | -1 when e passes lateral_limit | 10 |

    {cost_section}

    ## Starting State
    At rest at the reference's start, offset sideways by up to ``start_lateral`` (0.1 m) and
    turned by up to ``start_heading`` (0.2 rad), uniformly; or
    ``options={"start_pose": [x, y, phi]}`` (within ``lateral_limit`` of the reference's start,
    else ``ValueError``).

    ## Episode End
    Terminated in failure when the true distance to the reference position exceeds
    ``lateral_limit`` (0.5 m). Truncated when the reference ends (the observation carries no
    clock, so its end is a time limit, not a state), with ``info["is_success"]`` True when the
    robot is then within ``success_tolerance`` (5 cm) of it; and by the registered limit of 2400
    steps (120 s at 20 Hz; the built-in references end before it).

    ## Arguments
    ``gym.make("CFRTrajectoryTrack-v1", reference="circle", lateral_limit=0.5,
    success_tolerance=0.05, start_lateral=0.1, start_heading=0.2, tracking_scale=0.05,
    render_mode=None, control_hz=20, action_mode="motion", u_max=0.3, observe_true_pose=False,
    robot=None, randomisation=None, reward_weights=None, sim_config=None)``.

    ## Version History
    * v1: initial version (physics v3; the ids of this release are all v1).
    """

    _task: TrajectoryTask

    def __init__(
        self,
        reference: Any = "circle",
        lateral_limit: float = 0.5,
        success_tolerance: float = 0.05,
        start_lateral: float = 0.1,
        start_heading: float = 0.2,
        tracking_scale: float = 0.05,
        render_mode: str | None = None,
        control_hz: int = 20,
        action_mode: str = "motion",
        u_max: float = 0.3,
        observe_true_pose: bool = False,
        robot: Any = None,
        randomisation: Any = None,
        reward_weights: Any = None,
        sim_config: Any = None,
    ) -> None:
        arguments = {
            "reference": reference,
            "lateral_limit": lateral_limit,
            "success_tolerance": success_tolerance,
            "start_lateral": start_lateral,
            "start_heading": start_heading,
            "tracking_scale": tracking_scale,
            "control_hz": control_hz,
            "action_mode": action_mode,
            "u_max": u_max,
            "observe_true_pose": observe_true_pose,
            "robot": robot,
            "randomisation": randomisation,
            "reward_weights": reward_weights,
            "sim_config": sim_config,
        }
        batch, task = _build(1, arguments)
        super().__init__(batch, task, render_mode)

    @property
    def reference(self) -> Reference | None:
        """The env's fixed reference, published for policies; None with ``reference="random"``."""
        return self._task.fixed_reference

    @property
    def episode_reference(self) -> Reference:
        """The reference of the current episode (a new one at every reset with ``reference="random"``); for policies."""
        return _current_reference(self, 0)

    def current_reference(self, index: int = 0) -> Reference:
        """The reference of the current episode; ``index`` must be 0 (the vector env's method takes any sub-env)."""
        return _current_reference(self, index)


def _current_reference(env: Any, index: int) -> Reference:
    reference: Reference = episode_item(env, env._task.references, index, "reference")
    return reference


CFRTrajectoryTrackEnv.__doc__ = document_cost(document_observation(CFRTrajectoryTrackEnv.__doc__, trajectory_layout()))


class CFRTrajectoryTrackVectorEnv(CFRBaseVectorEnv):
    """``num_envs`` CFRTrajectoryTrack-v1 robots on one batched simulator; arguments as the single env's."""

    _task: TrajectoryTask

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = TASK.max_episode_steps,
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        options = env_arguments(CFRTrajectoryTrackEnv, kwargs)
        render_mode = options.pop("render_mode")
        batch, task = _build(check_num_envs(num_envs), options)
        super().__init__(num_envs, batch, task, max_episode_steps, render_mode, autoreset_mode)

    @property
    def reference(self) -> Reference | None:
        """The env's fixed reference, published for policies; None with ``reference="random"``."""
        return self._task.fixed_reference

    def current_reference(self, index: int = 0) -> Reference:
        """The reference of sub-env ``index``'s current episode (published for policies)."""
        return _current_reference(self, index)


#: what the kernels above inline from other modules: a change there must recompile them
_INLINED_SOURCES = readers.source_fingerprint(angles, kernel_tools)


@nb.njit(cache=True)
def _compiled_sources() -> int:
    return _INLINED_SOURCES


readers.discard_stale_kernels(__name__, _compiled_sources, _INLINED_SOURCES)

__all__ = [
    "CFRTrajectoryTrackEnv",
    "CFRTrajectoryTrackVectorEnv",
    "TrajectoryRewardWeights",
    "TrajectorySettings",
    "TrajectoryTask",
    "is_random_reference",
    "trajectory_layout",
]
