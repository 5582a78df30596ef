"""CFRParking-v1: park the compliant-framed robot at a goal pose, knowing only its encoders."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numba as nb
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from cfr_gym.envs import kernel_tools
from cfr_gym.envs.config import check_weights, from_mapping, is_real, real_numbers
from cfr_gym.envs.env_base import (
    CFRBaseEnv,
    CFRBaseVectorEnv,
    Task,
    check_heading,
    check_num_envs,
    document_cost,
    env_arguments,
    requested_start,
)
from cfr_gym.envs.kernel_tools import action_change, rows_of, weigh_terms
from cfr_gym.envs.observations import ObsEntry, ObservationLayout, document_observation, with_action
from cfr_gym.envs.robot_batch import RobotBatch
from cfr_gym.model import angles
from cfr_gym.model.angles import wrap_angle_compiled as wrap_angle
from cfr_gym.sim import readers
from cfr_gym.tasks import PARKING

FloatArray = NDArray[np.float64]

PARKING_ENTRIES = (
    ObsEntry("x", "x of O in the goal frame", "m", "±(arena_half_size + 5)"),
    ObsEntry("y", "y of O in the goal frame", "m", "±(arena_half_size + 5)"),
    ObsEntry("cos_heading", "cos(phi - phi_goal)", "-", "[-1, 1]"),
    ObsEntry("sin_heading", "sin(phi - phi_goal)", "-", "[-1, 1]"),
    ObsEntry("speed", "measured speed u (sensed wheel speeds)", "m/s", "±1.095"),
    ObsEntry("curvature", "measured curvature c (odometry bend, (16))", "1/m", "±5.79"),
)


def parking_layout(action_dim: int = 2) -> ObservationLayout:
    """CFRParking-v1's observation (and the ``observation`` of CFRParkingGoal-v1, in world coordinates)."""
    return with_action(PARKING_ENTRIES, "parking", action_dim)


PARKING_TERMS = ("progress", "distance", "goal", "heading", "stop", "traction", "smoothness", "success", "failure")
#: the kernel's settings vector, by name
SETTINGS = ("u_max", "step_seconds", "success_position", "success_speed", "success_heading", "arena_half_size",
            "heading_fade", "distance_scale", "stop_fade")  # fmt: skip
#: the kernel's error columns, by name
ERRORS = ("position", "heading", "speed", "odometry")

# compile-time column numbers for numba, each from its name
T_PROGRESS, T_DISTANCE, T_GOAL, T_HEADING, T_STOP, T_TRACTION, T_SMOOTH, T_SUCCESS, T_FAILURE = (
    PARKING_TERMS.index(n) for n in PARKING_TERMS
)
_U_MAX, _STEP_S, _TOL_POS, _TOL_SPEED, _TOL_HEADING, _ARENA, _NEAR, _FAR, _STOP = (SETTINGS.index(n) for n in SETTINGS)
ERR_POSITION, ERR_HEADING, ERR_SPEED, ERR_ODOMETRY = (ERRORS.index(n) for n in ERRORS)


#: write offsets of the observation (the previous action comes last, 2 or 4 floats)
_OBS = parking_layout()
OBS_X, OBS_Y, OBS_COS, OBS_SIN = (_OBS.index(n) for n in ("x", "y", "cos_heading", "sin_heading"))
OBS_U, OBS_C, OBS_ACTION = (_OBS.index(n) for n in ("speed", "curvature", "previous_action"))


@nb.njit(cache=True)
def _parking_kernel(
    state: FloatArray,
    goals: FloatArray,
    previous_error: FloatArray,
    actions: FloatArray,
    previous_actions: FloatArray,
    observe_true: bool,
    settings: FloatArray,
    weights: FloatArray,
    obs: NDArray[np.float32],
    world_obs: NDArray[np.float32],
    terms: FloatArray,
    reward: FloatArray,
    success: NDArray[np.bool_],
    failure: NDArray[np.bool_],
    errors: FloatArray,
    rows: NDArray[np.bool_],
) -> None:
    """Observation, reward terms, success and failure of the robots where ``rows`` is True, after a step."""
    n_act = actions.shape[1]
    for i in range(state.shape[0]):
        if not rows[i]:
            continue
        s = state[i]
        gx, gy, gphi = goals[i, 0], goals[i, 1], goals[i, 2]
        cg, sg = math.cos(gphi), math.sin(gphi)
        # what the agent sees: odometry (or the truth, if asked), in the goal frame
        ox, oy, ophi = readers.sensed_pose(s, observe_true)
        u_seen, c_seen = readers.measured_speed(s), readers.measured_curvature(s)
        dx, dy = ox - gx, oy - gy
        obs[i, OBS_X] = cg * dx + sg * dy
        obs[i, OBS_Y] = -sg * dx + cg * dy
        obs[i, OBS_COS] = math.cos(ophi - gphi)
        obs[i, OBS_SIN] = math.sin(ophi - gphi)
        obs[i, OBS_U] = u_seen
        obs[i, OBS_C] = c_seen
        world_obs[i, OBS_X] = ox
        world_obs[i, OBS_Y] = oy
        world_obs[i, OBS_COS] = math.cos(ophi)
        world_obs[i, OBS_SIN] = math.sin(ophi)
        world_obs[i, OBS_U] = u_seen
        world_obs[i, OBS_C] = c_seen
        for j in range(n_act):
            obs[i, OBS_ACTION + j] = actions[i, j]
            world_obs[i, OBS_ACTION + j] = actions[i, j]
        # how it really went: the true pose
        x, y, phi = readers.true_pose(s)
        e = math.hypot(x - gx, y - gy)
        heading_error = wrap_angle(phi - gphi)
        speed = readers.true_speed(s)
        errors[i, ERR_POSITION] = e
        errors[i, ERR_HEADING] = heading_error
        errors[i, ERR_SPEED] = speed
        errors[i, ERR_ODOMETRY] = readers.odometry_error(s)
        ok = (
            e <= settings[_TOL_POS]
            and abs(speed) <= settings[_TOL_SPEED]
            and abs(heading_error) <= settings[_TOL_HEADING]
        )
        out = max(abs(x), abs(y)) > settings[_ARENA]
        success[i] = ok
        failure[i] = out and not ok
        terms[i, T_PROGRESS] = (previous_error[i] - e) / (settings[_U_MAX] * settings[_STEP_S])
        terms[i, T_DISTANCE] = -e / settings[_FAR]
        gx_err = cg * (x - gx) + sg * (y - gy)
        gy_err = -sg * (x - gx) + cg * (y - gy)
        spread = abs(gx_err) + abs(gy_err) + 0.2 * (1.0 - math.cos(heading_error) + abs(math.sin(heading_error)))
        terms[i, T_GOAL] = -math.sqrt(spread + 0.1 * abs(speed) / settings[_U_MAX])
        terms[i, T_HEADING] = -abs(heading_error) / math.pi * math.exp(-e / settings[_NEAR])
        terms[i, T_STOP] = -abs(speed) / settings[_U_MAX] * math.exp(-e / settings[_STOP])
        terms[i, T_TRACTION] = -readers.peak_traction(s)
        terms[i, T_SMOOTH] = -action_change(actions, previous_actions, i)
        terms[i, T_SUCCESS] = 1.0 if ok else 0.0
        terms[i, T_FAILURE] = -1.0 if failure[i] else 0.0
        reward[i] = weigh_terms(terms, weights, i)
        previous_error[i] = e


@dataclass(frozen=True)
class ParkingRewardWeights:
    """Weights of the parking reward terms (each term is documented in ``CFRParkingEnv``)."""

    progress: float = 0.2
    distance: float = 0.0
    goal: float = 0.2
    heading: float = 0.1
    stop: float = 0.5
    traction: float = 0.005
    smoothness: float = 0.005
    success: float = 100.0
    failure: float = 10.0

    def __post_init__(self) -> None:
        check_weights(self)


@dataclass(frozen=True)
class ParkingSettings:
    """Task settings of CFRParking-v1 (the env's keyword arguments of the same names)."""

    goal_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_distance: tuple[float, float] = (1.0, 3.0)
    success_position: float = 0.02
    success_speed: float = 0.01
    success_heading: float = math.radians(10.0)
    arena_half_size: float = 5.0
    goal_conditioned: bool = False
    forward_only: bool = False

    def __post_init__(self) -> None:
        goal = real_numbers(self.goal_pose, "goal_pose", 3, "three finite numbers (x [m], y [m], phi [rad])")
        check_heading(goal[2], "goal_pose phi")  # not wrapped: the goal keeps the heading it was given
        object.__setattr__(self, "goal_pose", goal)
        low, high = real_numbers(
            self.start_distance, "start_distance", 2, "a (low, high) pair of distances [m] with 0 < low <= high"
        )
        if not (0.0 < low <= high):
            raise ValueError(
                f"start_distance must be (low, high) with 0 < low <= high [m], got {self.start_distance!r}"
            )
        object.__setattr__(self, "start_distance", (low, high))
        for name in ("success_position", "success_speed", "success_heading", "arena_half_size"):
            value = getattr(self, name)
            if not (is_real(value) and value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.success_heading > math.pi:
            raise ValueError(f"success_heading must lie in (0, pi] rad, got {self.success_heading!r}")
        if not isinstance(self.forward_only, bool):
            raise ValueError(f"forward_only must be a bool, got {self.forward_only!r}")
        reach = max(abs(goal[0]), abs(goal[1])) + high
        if not self.arena_half_size > reach:
            raise ValueError(
                f"arena_half_size must exceed |goal| + the largest start distance = {reach:g} m, "
                f"got {self.arena_half_size!r}"
            )


@dataclass(frozen=True)
class SuccessTolerance:
    """The parking success test: the true pose within ``position`` [m] of the goal, the heading within
    ``heading`` [rad] and the speed within ``speed`` [m/s]. The env's own: 0.02 m, radians(10), 0.01 m/s."""

    position: float
    heading: float
    speed: float


@dataclass(frozen=True)
class StartRegion:
    """Where episodes start: O at ``distance`` (low, high) [m] from the goal, and how far round it.

    ``spread`` in (0, 1] widens the start from "behind the goal, facing its heading" to anywhere:
    the bearing of O from the goal lies within ``spread`` x 180 deg of straight behind it, and the
    heading within ``spread`` x 180 deg of the goal's. At ``spread`` 1 (the env's own) both are
    uniform on the circle. A start curriculum (reverse curriculum generation: Florensa et al.
    2017) begins near and behind the goal and widens to the env's own region.
    """

    distance: tuple[float, float]
    spread: float = 1.0


class ParkingTask(Task):
    """Parking, batch-first: goals, starts, observation, reward, success (see ``CFRParkingEnv``)."""

    terms = PARKING_TERMS

    def __init__(self, batch: RobotBatch, settings: ParkingSettings, weights: ParkingRewardWeights) -> None:
        self.batch = batch
        self.settings = settings
        self.weights = weights
        n, act = batch.num_envs, batch.scaling.action_dim
        self.layout = parking_layout(act)
        self.obs_dim = self.layout.size
        self.goals = np.tile(np.asarray(settings.goal_pose), (n, 1))
        self.previous_error = np.zeros(n)
        values = {
            "u_max": batch.scaling.u_max,
            "step_seconds": batch.step_seconds,
            "success_position": settings.success_position,
            "success_speed": settings.success_speed,
            "success_heading": settings.success_heading,
            "arena_half_size": settings.arena_half_size,
            "heading_fade": 0.25,  # [m] the heading term fades in within about this distance of the goal
            "distance_scale": 3.0,  # [m] scale of the distance term
            "stop_fade": 0.05,  # [m] the stop term acts within about this distance of the goal
        }
        self._settings_vec = np.array([values[name] for name in SETTINGS])
        self._weights_vec = np.array([getattr(weights, t) for t in PARKING_TERMS])
        self.obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self.world_obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self.term_values = np.zeros((n, len(PARKING_TERMS)))
        self.reward = np.zeros(n)
        self.success = np.zeros(n, dtype=bool)
        self.failure = np.zeros(n, dtype=bool)
        self.errors = np.zeros((n, 4))
        self._all_rows = np.ones(n, dtype=bool)
        self.start_spread = 1.0  # see StartRegion

    # ------------------------------------------------------------------ spaces
    def observation_space(self) -> spaces.Space:
        robot = self.batch.robot
        reach = self.settings.arena_half_size + 5.0
        c_bound = 2.0 * robot.frame.deflection_stop / (robot.frame.length * math.cos(robot.frame.deflection_stop))
        bounds = {
            "x": (-reach, reach),
            "y": (-reach, reach),
            "cos_heading": (-1.0, 1.0),
            "sin_heading": (-1.0, 1.0),
            "speed": (-robot.max_speed, robot.max_speed),
            "curvature": (-c_bound, c_bound),
            "previous_action": (-1.0, 1.0),
        }
        box = self.layout.box(bounds)
        low = box.low
        if not self.settings.goal_conditioned:
            return box
        goal_reach = max(abs(v) for v in self.settings.goal_pose[:2]) + reach
        glow = np.array([-goal_reach, -goal_reach, -1.0, -1.0, -robot.max_speed], dtype=np.float32)
        goal_box = spaces.Box(low=glow, high=-glow, dtype=np.float32)
        wlow = low.copy()
        wlow[:2] = -goal_reach
        return spaces.Dict(
            {
                "observation": spaces.Box(low=wlow, high=-wlow, dtype=np.float32),
                "achieved_goal": goal_box,
                "desired_goal": goal_box,
            }
        )

    # ------------------------------------------------------------------- reset
    def draw_start(self, rng: np.random.Generator) -> FloatArray:
        """A start pose of O in the start region (:class:`StartRegion`; the env's own: 1-3 m from the
        goal at a uniform bearing, any heading)."""
        low, high = self.settings.start_distance
        distance = rng.uniform(low, high)
        bearing = rng.uniform(-math.pi, math.pi)
        heading = rng.uniform(-math.pi, math.pi)
        gx, gy, goal_heading = self.settings.goal_pose
        if self.start_spread < 1.0:  # behind the goal, facing its heading, within spread x 180 deg of both
            bearing = goal_heading + math.pi + self.start_spread * bearing
            heading = math.remainder(goal_heading + self.start_spread * heading, 2.0 * math.pi)
        return np.array([gx + distance * math.cos(bearing), gy + distance * math.sin(bearing), heading])

    @property
    def start_region(self) -> StartRegion:
        """The start region in force (see :meth:`set_start_region`)."""
        return StartRegion(self.settings.start_distance, self.start_spread)

    def set_start_region(self, distance: Any, spread: float) -> None:
        """Draw the next starts at ``distance`` (low, high) [m] from the goal within ``spread`` (0, 1]
        of the whole circle round it (:class:`StartRegion`); checked as the constructor's
        ``start_distance`` is (the arena must still hold the farthest start)."""
        if not (is_real(spread) and 0.0 < float(spread) <= 1.0):
            raise ValueError(f"start spread must lie in (0, 1] (1: any bearing and heading), got {spread!r}")
        self.settings = replace(self.settings, start_distance=distance)
        self.start_spread = float(spread)

    def check_start(self, pose: FloatArray) -> None:
        """A user start pose must lie inside the arena."""
        half = self.settings.arena_half_size
        if max(abs(pose[0]), abs(pose[1])) >= half:
            raise ValueError(f"start_pose (x, y) must lie within the arena |x|, |y| < {half:g} m, got {pose.tolist()}")

    def reset_one(self, index: int, rng: np.random.Generator, options: dict[str, Any]) -> dict[str, Any]:
        """Start episode ``index``; returns its reset info."""
        pose = requested_start(options)
        if pose is None:
            pose = self.draw_start(rng)
        else:
            self.check_start(pose)
        self.batch.reset_robot(index, pose, rng)
        self.previous_error[index] = math.hypot(pose[0] - self.goals[index, 0], pose[1] - self.goals[index, 1])
        return {"goal_pose": self.goals[index].copy(), "start_pose": pose}

    # -------------------------------------------------------------------- step
    def evaluate(self, actions: FloatArray) -> None:
        """Fill ``obs``, ``reward``, ``success``, ``failure``, ``term_values``, ``errors`` after a step."""
        b = self.batch
        _parking_kernel(
            b.state,
            self.goals,
            self.previous_error,
            actions,
            b.previous_action,
            b.observe_true,
            self._settings_vec,
            self._weights_vec,
            self.obs,
            self.world_obs,
            self.term_values,
            self.reward,
            self.success,
            self.failure,
            self.errors,
            self._all_rows,
        )
        if self.settings.goal_conditioned:
            obs = self.observation_dict()
            self.reward[:] = self.compute_reward(obs["achieved_goal"], obs["desired_goal"], None)

    def observe_reset(self, indices: NDArray[np.intp]) -> None:
        """Observations of freshly reset robots ``indices`` (previous action zero); other rows untouched."""
        b = self.batch
        zeros = np.zeros_like(b.previous_action)
        obs, world = np.empty_like(self.obs), np.empty_like(self.world_obs)
        errors = np.empty_like(self.errors)
        _parking_kernel(
            b.state,
            self.goals,
            self.previous_error.copy(),
            zeros,
            zeros,
            b.observe_true,
            self._settings_vec,
            self._weights_vec,
            obs,
            world,
            np.empty_like(self.term_values),
            np.empty_like(self.reward),
            np.empty_like(self.success),
            np.empty_like(self.failure),
            errors,
            rows_of(indices, b.num_envs),
        )
        self.obs[indices] = obs[indices]
        self.world_obs[indices] = world[indices]
        self.errors[indices] = errors[indices]
        self.success[indices] = False
        self.failure[indices] = False

    def observation_dict(self) -> dict[str, NDArray[np.float32]]:
        """The goal-conditioned observation of every robot (``(N, ...)`` arrays)."""
        achieved = np.empty((self.batch.num_envs, 5), dtype=np.float32)
        achieved[:, :5] = self.world_obs[:, :5]
        desired = np.empty_like(achieved)
        desired[:, 0:2] = self.goals[:, 0:2]
        desired[:, 2] = np.cos(self.goals[:, 2])
        desired[:, 3] = np.sin(self.goals[:, 2])
        desired[:, 4] = 0.0
        return {"observation": self.world_obs.copy(), "achieved_goal": achieved, "desired_goal": desired}

    def observations(self) -> NDArray[np.float32] | dict[str, NDArray[np.float32]]:
        return self.observation_dict() if self.settings.goal_conditioned else self.obs.copy()

    @property
    def success_tolerance(self) -> SuccessTolerance:
        """The success test in force (see :meth:`set_success_tolerance`)."""
        s = self.settings
        return SuccessTolerance(s.success_position, s.success_heading, s.success_speed)

    def set_success_tolerance(self, position: float, heading: float, speed: float) -> None:
        """Judge success from now on within ``position`` [m], ``heading`` [rad] and ``speed`` [m/s].

        Checked as the constructor's ``success_position``, ``success_heading`` and
        ``success_speed`` are (positive and finite, the heading at most pi); the step's success,
        its termination and ``compute_reward`` all use it.
        """
        settings = replace(self.settings, success_position=position, success_heading=heading, success_speed=speed)
        self.settings = settings
        self._settings_vec[_TOL_POS] = settings.success_position
        self._settings_vec[_TOL_HEADING] = settings.success_heading
        self._settings_vec[_TOL_SPEED] = settings.success_speed

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: object) -> np.ndarray:
        """Sparse goal-conditioned reward: 0 where the achieved goal meets all three tolerances, else -1.

        The tolerances are the ones in force when it is called (:meth:`set_success_tolerance`), so
        HER relabels stored transitions against the current test.

        Vectorised over leading axes, as HER's relabelling needs. The achieved goal is what the
        agent sees (odometry pose and measured speed).
        """
        a = np.asarray(achieved_goal, dtype=np.float64)
        d = np.asarray(desired_goal, dtype=np.float64)
        position = np.hypot(a[..., 0] - d[..., 0], a[..., 1] - d[..., 1])
        heading = np.abs(
            np.arctan2(a[..., 3] * d[..., 2] - a[..., 2] * d[..., 3], a[..., 2] * d[..., 2] + a[..., 3] * d[..., 3])
        )
        speed = np.abs(a[..., 4] - d[..., 4])
        s = self.settings
        ok = (position <= s.success_position) & (heading <= s.success_heading) & (speed <= s.success_speed)
        return ok.astype(np.float64) - 1.0

    def step_info(self) -> dict[str, Any]:
        """Task facts of every robot, ``(N, ...)`` arrays."""
        return {
            "position_error": self.errors[:, ERR_POSITION].copy(),
            "heading_error": self.errors[:, ERR_HEADING].copy(),
            "speed": self.errors[:, ERR_SPEED].copy(),
            "odometry_error": self.errors[:, ERR_ODOMETRY].copy(),
            "goal_pose": self.goals.copy(),
        }

    def render_extras(self, index: int) -> dict[str, Any]:
        return {"goal_pose": tuple(self.goals[index]), "goal_radius": self.settings.success_position}


def forward_only_space(action_mode: str) -> spaces.Box:
    """The forward-only action space: ``a_u`` in [0, 1] (u in [0, u_max]), ``a_c`` in [-1, 1].

    A Box with low 0 rather than a remapping of [-1, 1]: the published ``action_scaling``
    (``u = a_u u_max``) stays true, so a forward-only law runs unchanged in either env.
    """
    if action_mode != "motion":
        raise ValueError(f"forward_only=True needs action_mode='motion' (u is an action there), got {action_mode!r}")
    return spaces.Box(np.array([0.0, -1.0], dtype=np.float32), np.array([1.0, 1.0], dtype=np.float32))


def check_forward(actions: Any) -> None:
    """``ValueError`` if any speed action ``a_u`` is negative (forward-only envs)."""
    a_u = np.asarray(actions, dtype=np.float64).reshape(-1, 2)[:, 0]
    if np.any(a_u < 0.0):
        raise ValueError(f"action[0] (speed) must lie in [0, 1] with forward_only=True, got {float(a_u.min())!r}")


def _build(num_envs: int, goal_conditioned: bool, **arguments: Any) -> tuple[RobotBatch, ParkingTask]:
    batch = RobotBatch.from_env_arguments(num_envs, arguments)
    weights = from_mapping(ParkingRewardWeights, arguments.pop("reward_weights"), "reward_weights")
    settings = ParkingSettings(
        goal_pose=arguments.pop("goal_pose"),
        start_distance=arguments.pop("start_distance"),
        goal_conditioned=goal_conditioned,
        **arguments,
    )
    return batch, ParkingTask(batch, settings, weights)


class AdjustableSuccess:
    """The success test of a parking env (single and vector alike), readable and settable while it runs.

    A success curriculum (:class:`cfr_gym.agents.curriculum.SuccessCurriculum`) tightens it
    during training; through SB3's ``VecEnv`` use ``venv.env_method("set_success_tolerance", ...)``
    and ``venv.get_attr("success_tolerance")``.
    """

    _task: ParkingTask

    @property
    def success_tolerance(self) -> SuccessTolerance:
        """The success test in force: position [m], heading [rad], speed [m/s]."""
        return self._task.success_tolerance

    def set_success_tolerance(self, position: float, heading: float, speed: float | None = None) -> None:
        """Judge success from the next step on within ``position`` [m], ``heading`` [rad] and
        ``speed`` [m/s] (default: the speed tolerance in force).

        Success (``info["is_success"]``, the termination and the success reward) and, for
        ``CFRParkingGoal-v1``, ``compute_reward`` use it; a value the constructor would refuse
        raises ``ValueError`` naming it. Episodes under way keep running: only the test changes.
        """
        current = self._task.success_tolerance
        self._task.set_success_tolerance(position, heading, current.speed if speed is None else speed)

    @property
    def start_region(self) -> StartRegion:
        """Where the next episodes start: distance (low, high) [m] from the goal and spread (0, 1]."""
        return self._task.start_region

    def set_start_region(self, distance: Any, spread: float = 1.0) -> None:
        """Start the next episodes (each reset without a ``start_pose``) at ``distance`` (low, high) [m]
        from the goal, within ``spread`` in (0, 1] of the circle behind it (:class:`StartRegion`; 1:
        any bearing, any heading, the env's own). ``ValueError`` naming the value for a bad one.
        For a start curriculum: the evaluation env, built apart, keeps its own region."""
        self._task.set_start_region(distance, spread)


class CFRParkingEnv(AdjustableSuccess, CFRBaseEnv):
    """Park the compliant-framed robot at a goal pose, knowing only its encoders.

    ## Description
    The robot has two differentially driven axles joined by a spring-steel strip that bends to
    steer (Albiston 2003). It cannot turn on the spot (``|c| <= c_max`` = 2.91 1/m), its wheels
    are motor loops with their own dynamics (1 kHz physics), and it knows its pose only by
    integrating quantised encoder counts (odometry). The task: bring the equivalent centre O to
    the goal pose, slow, and facing the goal heading.

    ## Action Space
    ``Box(-1, 1, (2,), float32)``: ``(a_u, a_c)`` maps linearly to the commanded speed
    ``u = a_u u_max`` (u_max = 0.3 m/s) and curvature ``c = a_c c_max``; see
    ``env.unwrapped.action_scaling``. With ``action_mode="wheels"`` it is ``Box(-1, 1, (4,))``:
    four wheel-speed set-points (LF, RF, LR, RR) times ``wheel_speed_max`` [rad/s], which may bend
    the frame out of pure bending (and cost traction). Actions outside [-1, 1] or non-finite raise
    ``ValueError``; nothing is clipped.

    ## Observation Space
    ``Box(float32)``, from odometry (the true pose only with ``observe_true_pose=True``),
    expressed in the goal frame:

    {observation_table}

    ``CFRParkingGoal-v1`` (:class:`CFRParkingGoalEnv`) is the goal-conditioned form, a ``Dict`` for HER:
    ``observation`` (the table above in world coordinates), ``achieved_goal`` = (x, y, cos phi,
    sin phi, u) from odometry, ``desired_goal`` = the goal with u = 0; ``compute_reward`` is
    vectorised.

    ## Rewards
    The sum of named, weighted terms (``reward_weights``: a dict or ``ParkingRewardWeights``);
    each weighted value is in ``info["reward/<term>"]`` (e.g. ``info["reward/progress"]``).
    ``e`` is the true distance to the goal:

    | term | value | default weight |
    |---|---|---|
    | progress | (e_prev - e) / (u_max dt): 1 for a step at full speed towards the goal | 0.2 |
    | distance | -e / 3 m (a cost of time spent away from the goal) | 0.0 |
    | goal | -sqrt(abs(dx) + abs(dy) + 0.2 h + 0.1 abs(u) / u_max), h = 1 - cos + abs(sin) of the heading error | 0.2 |
    | heading | -abs(heading error) / pi * exp(-e / 0.25 m) | 0.1 |
    | stop | -abs(speed) / u_max * exp(-e / 0.05 m): come to rest at the goal | 0.5 |
    | traction | -(peak traction usage of the step, 1.0 = at mu N) | 0.005 |
    | smoothness | -mean squared change of the action | 0.005 |
    | success | 1 on success | 100 |
    | failure | -1 on leaving the arena | 10 |

    The goal term (goal-frame dx, dy [m]) is sharp near the goal, in the manner of highway-env's
    parking reward. Goal-conditioned: the sparse ``compute_reward`` (0 when all three tolerances hold on the
    achieved goal, else -1) replaces the sum.

    {cost_section}

    ## Starting State
    At rest, frame straight, O at 1-3 m (``start_distance``) from the goal at a uniform bearing,
    with a uniform heading; ``reset(options={"start_pose": [x, y, phi]})`` sets it instead.

    ## Episode End
    Terminated on success: true position error <= 2 cm, true speed <= 1 cm/s and true heading
    error <= 10 degrees (``success_position``, ``success_speed``, ``success_heading``; while the
    env runs, ``env.unwrapped.set_success_tolerance(position, heading, speed)`` changes them and
    ``success_tolerance`` reads them, for a curriculum); or on
    leaving the arena ``|x|, |y| > arena_half_size`` (5 m). Truncated by the registered time limit,
    1200 steps (60 s at 20 Hz): the thesis controller parks from 3 m in 22-38 s. With another
    ``control_hz`` pass ``max_episode_steps`` to ``gym.make``.
    After ``terminated``, ``step()`` raises ``gymnasium.error.ResetNeeded`` until ``reset()``
    (stepping on would pay the terminal reward again).

    ## Arguments
    ``gym.make("CFRParking-v1", render_mode=None, control_hz=20, action_mode="motion",
    u_max=0.3, observe_true_pose=False, robot=None, randomisation=None, reward_weights=None,
    goal_pose=(0, 0, 0), start_distance=(1.0, 3.0), success_position=0.02, success_speed=0.01,
    success_heading=radians(10), arena_half_size=5.0, sim_config=None, forward_only=False)``.
    ``forward_only=True`` (motion mode only) makes the action space ``Box([0, -1], [1, 1])``: u in
    [0, u_max], the thesis's cusp-free class; a negative speed action raises ``ValueError``.
    ``randomisation``: a dict or ``RandomisationConfig`` (plant mismatch, encoder counts,
    friction, odometry noise), redrawn at every reset.

    ## Version History
    * v0: initial version.
    """

    _task: ParkingTask

    def __init__(
        self,
        render_mode: str | None = None,
        control_hz: int = 20,
        action_mode: str = "motion",
        u_max: float = 0.3,
        observe_true_pose: bool = False,
        robot: Any = None,
        randomisation: Any = None,
        reward_weights: Any = None,
        goal_pose: Any = (0.0, 0.0, 0.0),
        start_distance: Any = (1.0, 3.0),
        success_position: float = 0.02,
        success_speed: float = 0.01,
        success_heading: float = math.radians(10.0),
        arena_half_size: float = 5.0,
        sim_config: Any = None,
        forward_only: bool = False,
    ) -> None:
        arguments = {
            "control_hz": control_hz,
            "action_mode": action_mode,
            "u_max": u_max,
            "observe_true_pose": observe_true_pose,
            "robot": robot,
            "randomisation": randomisation,
            "reward_weights": reward_weights,
            "goal_pose": goal_pose,
            "start_distance": start_distance,
            "success_position": success_position,
            "success_speed": success_speed,
            "success_heading": success_heading,
            "arena_half_size": arena_half_size,
            "sim_config": sim_config,
            "forward_only": forward_only,
        }
        batch, task = _build(1, goal_conditioned=self.goal_conditioned, **arguments)
        super().__init__(batch, task, render_mode)
        if task.settings.forward_only:
            self.action_space = forward_only_space(action_mode)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._task.settings.forward_only:
            check_forward(action)
        return super().step(action)

    goal_conditioned = False


CFRParkingEnv.__doc__ = document_cost(document_observation(CFRParkingEnv.__doc__, parking_layout()))


class GoalConditionedReward:
    """``compute_reward`` of the goal-conditioned forms (single and vector alike), as HER needs it."""

    _task: ParkingTask

    def compute_reward(self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any) -> np.ndarray:
        """0 where the achieved goal meets all three success tolerances, else -1; vectorised."""
        return self._task.compute_reward(achieved_goal, desired_goal, info)


class CFRParkingGoalEnv(GoalConditionedReward, CFRParkingEnv):
    """CFRParking-v1 in goal-conditioned form for HER (``CFRParkingGoal-v1``); see :class:`CFRParkingEnv`.

    Observation: ``Dict(observation, achieved_goal, desired_goal)``; reward: the sparse, vectorised
    :meth:`compute_reward`.
    """

    _task: ParkingTask
    goal_conditioned = True


class CFRParkingVectorEnv(AdjustableSuccess, CFRBaseVectorEnv):
    """``num_envs`` CFRParking-v1 robots on one batched simulator (``gym.make_vec(..., "vector_entry_point")``).

    Takes the keyword arguments of :class:`CFRParkingEnv` plus ``num_envs``,
    ``max_episode_steps`` (its own time limit; the registered one by default) and
    ``autoreset_mode`` (see :class:`~cfr_gym.envs.env_base.CFRBaseVectorEnv`).
    """

    _task: ParkingTask

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = PARKING.max_episode_steps,
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        options = env_arguments(CFRParkingEnv, kwargs)
        render_mode = options.pop("render_mode")
        batch, task = _build(check_num_envs(num_envs), goal_conditioned=self.goal_conditioned, **options)
        super().__init__(num_envs, batch, task, max_episode_steps, render_mode, autoreset_mode)
        if task.settings.forward_only:
            self.single_action_space = forward_only_space(options["action_mode"])
            self.action_space = batch_space(self.single_action_space, num_envs)

    def advance(self, actions: Any) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        if self._task.settings.forward_only:
            check_forward(actions)
        return super().advance(actions)

    goal_conditioned = False


class CFRParkingGoalVectorEnv(GoalConditionedReward, CFRParkingVectorEnv):
    """``num_envs`` CFRParkingGoal-v1 robots on one batched simulator."""

    _task: ParkingTask
    goal_conditioned = True


#: what the kernels above inline from other modules: a change there must recompile them
_INLINED_SOURCES = readers.source_fingerprint(angles, kernel_tools)


@nb.njit(cache=True)
def _compiled_sources() -> int:
    return _INLINED_SOURCES


readers.discard_stale_kernels(__name__, _compiled_sources, _INLINED_SOURCES)
