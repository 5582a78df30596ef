"""CFRPathFollow-v1: follow a path at a desired speed, knowing only the encoders."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba as nb
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from numpy.typing import NDArray

from cfr_gym.envs import kernel_tools
from cfr_gym.envs.config import check_weights, from_mapping, is_real, real_number, real_numbers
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
from cfr_gym.envs.observations import ObsEntry, ObservationLayout, document_observation, with_action
from cfr_gym.envs.robot_batch import RobotBatch
from cfr_gym.model import angles
from cfr_gym.model.angles import wrap_angle_compiled as wrap_angle
from cfr_gym.paths import Path, make_path
from cfr_gym.sim import readers
from cfr_gym.tasks import PATH_FOLLOWING

FloatArray = NDArray[np.float64]

PATH_ENTRIES = (
    ObsEntry("lateral_error", "signed lateral error (+ = robot left of the path)", "m", "±(lateral_limit + 1)"),
    ObsEntry("sin_heading_error", "sin(heading error)", "-", "[-1, 1]"),
    ObsEntry("cos_heading_error", "cos(heading error)", "-", "[-1, 1]"),
    ObsEntry(
        "along_error",
        "along-path error s - s_ref, s_ref = s_start + s_des t (clipped, as documented, to ±2 m)",
        "m",
        "±2",
    ),
    ObsEntry("arc_length", "arc length s of the path point (paths are at most 100 m long)", "m", "[0, 100]"),
    ObsEntry("path_curvature", "path curvature at s", "1/m", "±c_max"),
    ObsEntry(
        "preview",
        "preview: path points 0.2 ... 1.0 m ahead, (x, y) in the robot frame",
        "m",
        "±(2 + lateral_limit)",
        10,
    ),
    ObsEntry("speed", "measured speed u", "m/s", "±1.095"),
    ObsEntry("curvature", "measured curvature c", "1/m", "±5.79"),
    ObsEntry("s_des", "desired path speed s_des", "m/s", "[0, u_max]"),
)


def path_layout(action_dim: int = 2) -> ObservationLayout:
    """CFRPathFollow-v1's observation."""
    return with_action(PATH_ENTRIES, "path", action_dim)


PATH_TERMS = ("progress", "cross_track", "heading", "speed", "traction", "smoothness", "success", "failure")
PREVIEW_DISTANCES = (0.2, 0.4, 0.6, 0.8, 1.0)  # [m] ahead of the nearest point
ALONG_ERROR_CLIP = 2.0  # [m]
END_TOLERANCE = 0.02  # [m] short of the path's end counts as its end
#: [m] the longest path the env takes: the arc-length observation's bound, the same for every path
#: (so a model trained on one path loads against any other)
MAX_PATH_LENGTH = 100.0

#: the path table's columns (cfr_gym.paths.Path.table), by name
TABLE_COLUMNS = ("s", "x", "y", "heading", "curvature")
#: the kernel's settings vector, by name
SETTINGS = ("u_max", "step_seconds", "lateral_limit", "cross_track_scale", "search_window")
#: the kernel's error columns, by name (reported as the info keys lateral_error, ..., odometry_error)
ERRORS = ("lateral", "heading", "along", "s", "s_ref", "odometry")

# compile-time column numbers for numba, each from its name
_S, _X, _Y, _H, _K = (TABLE_COLUMNS.index(n) for n in TABLE_COLUMNS)
_U_MAX, _STEP_S, _LATERAL_LIMIT, _CROSS_SCALE, _WINDOW = (SETTINGS.index(n) for n in SETTINGS)
ERR_LATERAL, ERR_HEADING, ERR_ALONG, ERR_S, ERR_S_REF, ERR_ODOMETRY = (ERRORS.index(n) for n in ERRORS)
T_PROGRESS, T_CROSS_TRACK, T_HEADING, T_SPEED, T_TRACTION, T_SMOOTH, T_SUCCESS, T_FAILURE = (
    PATH_TERMS.index(n) for n in PATH_TERMS
)


#: write offsets of the observation (the previous action comes last, 2 or 4 floats)
_OBS = path_layout()
OBS_LATERAL, OBS_SIN, OBS_COS = (_OBS.index(n) for n in ("lateral_error", "sin_heading_error", "cos_heading_error"))
OBS_ALONG, OBS_S, OBS_KAPPA = (_OBS.index(n) for n in ("along_error", "arc_length", "path_curvature"))
OBS_PREVIEW, OBS_U, OBS_C = (_OBS.index(n) for n in ("preview", "speed", "curvature"))
OBS_S_DES, OBS_ACTION = _OBS.index("s_des"), _OBS.index("previous_action")


@nb.njit(cache=True)
def _interpolate(table: FloatArray, size: int, s: float) -> tuple[float, float, float, float]:
    """(x, y, heading, curvature) at arc length ``s`` (clamped to the path), linear in the table."""
    s = min(max(s, table[0, _S]), table[size - 1, _S])
    k = int(np.searchsorted(table[:size, _S], s)) - 1
    k = min(max(k, 0), size - 2)
    span = table[k + 1, _S] - table[k, _S]
    t = (s - table[k, _S]) / span if span > 0.0 else 0.0
    out0 = table[k, _X] + t * (table[k + 1, _X] - table[k, _X])
    out1 = table[k, _Y] + t * (table[k + 1, _Y] - table[k, _Y])
    out2 = table[k, _H] + t * (table[k + 1, _H] - table[k, _H])
    out3 = table[k, _K] + t * (table[k + 1, _K] - table[k, _K])
    return out0, out1, out2, out3


@nb.njit(cache=True)
def _nearest(table: FloatArray, size: int, px: float, py: float, s_hint: float, window: float) -> float:
    """Arc length of the path point nearest (px, py), searched within ``window`` of ``s_hint``.

    The best table sample, then the orthogonal projection onto its two adjacent segments, so the
    result is continuous and never jumps to another branch of a path that crosses itself.
    """
    column = table[:size, _S]
    lo = max(int(np.searchsorted(column, s_hint - window)) - 1, 0)
    hi = min(int(np.searchsorted(column, s_hint + window)) + 1, size)
    best, best_d2 = lo, math.inf
    for k in range(lo, hi):
        d2 = (table[k, _X] - px) ** 2 + (table[k, _Y] - py) ** 2
        if d2 < best_d2:
            best, best_d2 = k, d2
    s_best, d_best = table[best, _S], best_d2
    for a in (best - 1, best):
        if a < 0 or a + 1 >= size:
            continue
        ex, ey = table[a + 1, _X] - table[a, _X], table[a + 1, _Y] - table[a, _Y]
        e2 = ex * ex + ey * ey
        if e2 <= 0.0:
            continue
        t = min(max(((px - table[a, _X]) * ex + (py - table[a, _Y]) * ey) / e2, 0.0), 1.0)
        qx, qy = table[a, _X] + t * ex, table[a, _Y] + t * ey
        d2 = (qx - px) ** 2 + (qy - py) ** 2
        if d2 <= d_best:
            s_best, d_best = table[a, _S] + t * (table[a + 1, _S] - table[a, _S]), d2
    return s_best


@nb.njit(cache=True)
def _path_kernel(
    state: FloatArray,
    tables: FloatArray,
    sizes: NDArray[np.int64],
    s_start: FloatArray,
    s_seen: FloatArray,
    s_true: FloatArray,
    time_budget: FloatArray,
    s_des_of: FloatArray,
    actions: FloatArray,
    previous_actions: FloatArray,
    observe_true: bool,
    settings: FloatArray,
    weights: FloatArray,
    preview: FloatArray,
    obs: NDArray[np.float32],
    terms: FloatArray,
    reward: FloatArray,
    success: NDArray[np.bool_],
    failure: NDArray[np.bool_],
    out_of_time: NDArray[np.bool_],
    errors: FloatArray,
    rows: NDArray[np.bool_],
) -> None:
    """Path errors, observation, reward terms and episode ends of the robots where ``rows`` is True, after a step."""
    n_preview = preview.shape[0]
    for i in range(state.shape[0]):
        if not rows[i]:
            continue
        st, table, size = state[i], tables[i], sizes[i]
        s_des = s_des_of[i]
        length = table[size - 1, _S]
        elapsed = readers.elapsed_time(st)
        # what the agent sees: the path relative to the odometry pose (or the truth, if asked)
        ox, oy, ophi = readers.sensed_pose(st, observe_true)
        s_obs = _nearest(table, size, ox, oy, s_seen[i], settings[_WINDOW])
        s_seen[i] = s_obs
        xs, ys, hs, ks = _interpolate(table, size, s_obs)
        s_ref = min(s_start[i] + s_des * elapsed, length)
        obs[i, OBS_LATERAL] = -math.sin(hs) * (ox - xs) + math.cos(hs) * (oy - ys)
        heading_seen = wrap_angle(ophi - hs)
        obs[i, OBS_SIN] = math.sin(heading_seen)
        obs[i, OBS_COS] = math.cos(heading_seen)
        obs[i, OBS_ALONG] = min(max(s_obs - s_ref, -ALONG_ERROR_CLIP), ALONG_ERROR_CLIP)
        obs[i, OBS_S] = s_obs
        obs[i, OBS_KAPPA] = ks
        cphi, sphi = math.cos(ophi), math.sin(ophi)
        for k in range(n_preview):
            px, py, _, _ = _interpolate(table, size, s_obs + preview[k])
            obs[i, OBS_PREVIEW + 2 * k] = cphi * (px - ox) + sphi * (py - oy)
            obs[i, OBS_PREVIEW + 1 + 2 * k] = -sphi * (px - ox) + cphi * (py - oy)
        u_seen = readers.measured_speed(st)
        obs[i, OBS_U] = u_seen
        obs[i, OBS_C] = readers.measured_curvature(st)
        obs[i, OBS_S_DES] = s_des
        for j in range(actions.shape[1]):
            obs[i, OBS_ACTION + j] = actions[i, j]
        # how it really went: the true pose against the path
        x, y, phi = readers.true_pose(st)
        s_prev = s_true[i]
        s_now = _nearest(table, size, x, y, s_prev, settings[_WINDOW])
        s_true[i] = s_now
        xt, yt, ht, _ = _interpolate(table, size, s_now)
        lateral = -math.sin(ht) * (x - xt) + math.cos(ht) * (y - yt)
        heading_error = wrap_angle(phi - ht)
        errors[i, ERR_LATERAL] = lateral
        errors[i, ERR_HEADING] = heading_error
        errors[i, ERR_ALONG] = s_now - s_ref
        errors[i, ERR_S] = s_now
        errors[i, ERR_S_REF] = s_ref
        errors[i, ERR_ODOMETRY] = readers.odometry_error(st)
        done = s_now >= length - END_TOLERANCE
        # the distance from the path, not the lateral error alone: past either end of the path the
        # projection sticks to the end point, where the lateral error stays small however far it goes
        lost = math.hypot(x - xt, y - yt) > settings[_LATERAL_LIMIT]
        success[i] = done and not lost
        failure[i] = lost
        out_of_time[i] = elapsed > time_budget[i]
        terms[i, T_PROGRESS] = min((s_now - s_prev) / (s_des * settings[_STEP_S]), 1.0)  # no gain in outrunning s_des
        terms[i, T_CROSS_TRACK] = -abs(lateral) / settings[_CROSS_SCALE]
        terms[i, T_HEADING] = -abs(heading_error) / math.pi
        terms[i, T_SPEED] = -abs(u_seen - s_des) / settings[_U_MAX]
        terms[i, T_TRACTION] = -readers.peak_traction(st)
        terms[i, T_SMOOTH] = -action_change(actions, previous_actions, i)
        terms[i, T_SUCCESS] = 1.0 if success[i] else 0.0
        terms[i, T_FAILURE] = -1.0 if failure[i] else 0.0
        reward[i] = weigh_terms(terms, weights, i)


def start_arc_length(path: Path, pose: FloatArray, lateral_limit: float) -> float:
    """Arc length [m] where an episode from ``pose`` = (x [m], y [m], phi [rad]) starts on ``path``.

    Every place where the path passes near the start (each local minimum of the distance along
    the path) within ``lateral_limit`` [m] is a candidate; the earliest one whose tangent the start
    heading does not face away from (within 90 deg) wins, else the earliest. So a start just behind
    a closed path's start point begins its lap, not its end, and a start near a crossing begins on
    the branch it faces, not on whichever branch happens to be a millimetre nearer. A start farther
    than ``lateral_limit`` from every point of the path (e.g. beyond its end) raises ``ValueError``.
    """
    px, py, phi = (float(v) for v in pose)
    d = np.hypot(path.x - px, path.y - py)
    lower_left = np.concatenate(([True], d[1:] <= d[:-1]))
    lower_right = np.concatenate((d[:-1] <= d[1:], [True]))
    candidates = []
    for k in np.flatnonzero(lower_left & lower_right & (d < lateral_limit + path.spacing)):
        s = path.nearest((px, py), s_hint=float(path.s[k]), window=2.0 * path.spacing)
        near = path.position(s)
        distance = math.hypot(px - float(near[0]), py - float(near[1]))
        if distance < lateral_limit:
            facing = abs(angles.wrap_angle(phi - float(path.heading_at(s)))) <= math.pi / 2
            candidates.append((not facing, s))
    if not candidates:
        raise ValueError(
            f"start_pose must lie within lateral_limit = {lateral_limit:g} m of the path (distance to its "
            f"nearest point), got {float(d.min()):.4g} m away"
        )
    return float(min(candidates)[1])


def is_random_path_spec(path: Any) -> bool:
    """True for a path drawn anew at every reset: ``"random"`` or a ``{"type": "random", ...}`` dict
    without a recorded profile (such a dict, e.g. ``{"type": "random", "length": 3}``, sets the
    options of every draw; one with ``amplitudes``, ``wavelengths`` and ``phases`` is one fixed path)."""
    if isinstance(path, str):
        return path == "random"
    if isinstance(path, dict) and path.get("type") == "random":
        return not any(key in path for key in ("amplitudes", "wavelengths", "phases"))
    return False


@dataclass(frozen=True)
class PathRewardWeights:
    """Weights of the path-following reward terms (each term is documented in ``CFRPathFollowEnv``)."""

    progress: float = 0.1
    cross_track: float = 0.1
    heading: float = 0.05
    speed: float = 0.1
    traction: float = 0.005
    smoothness: float = 0.005
    success: float = 10.0
    failure: float = 10.0

    def __post_init__(self) -> None:
        check_weights(self)


@dataclass(frozen=True)
class PathSettings:
    """Task settings of CFRPathFollow-v1 (the env's keyword arguments of the same names).

    ``s_des`` is a speed [m/s] or a ``(low, high)`` range drawn uniformly at every reset.
    """

    s_des: float | tuple[float, float] = 0.1
    lateral_limit: float = 0.5
    start_lateral: float = 0.2
    start_heading: float = 0.4

    def __post_init__(self) -> None:
        meaning = "a speed or a (low, high) range [m/s]"
        speeds: tuple[float, ...] | None = (real_number(self.s_des, "s_des", "m/s"),) if is_real(self.s_des) else None
        if speeds is None:
            speeds = real_numbers(self.s_des, "s_des", (1, 2), meaning)
        if not all(0.0 < v <= 0.3 for v in speeds) or speeds[0] > speeds[-1]:
            raise ValueError(f"s_des must lie in (0, 0.3] m/s (a range low <= high), got {self.s_des!r}")
        object.__setattr__(
            self, "s_des", float(speeds[0]) if len(speeds) == 1 else (float(speeds[0]), float(speeds[1]))
        )
        for name, high in (("lateral_limit", 5.0), ("start_lateral", 5.0), ("start_heading", math.pi / 2)):
            value = getattr(self, name)
            low_ok = is_real(value) and (value > 0 if name == "lateral_limit" else value >= 0)
            if not (low_ok and value <= high):
                raise ValueError(
                    f"{name} must lie in {'(0' if name == 'lateral_limit' else '[0'}, {high:g}], got {value!r}"
                )
            object.__setattr__(self, name, float(value))
        if self.start_lateral >= self.lateral_limit:
            raise ValueError(f"start_lateral must be below lateral_limit = {self.lateral_limit:g} m")

    @property
    def s_des_range(self) -> tuple[float, float]:
        """(low, high) of the desired speed [m/s]."""
        return self.s_des if isinstance(self.s_des, tuple) else (self.s_des, self.s_des)


class PathTask(Task):
    """Path following, batch-first: paths, starts, errors, observation, reward (see ``CFRPathFollowEnv``)."""

    terms = PATH_TERMS

    def __init__(self, batch: RobotBatch, path: Any, settings: PathSettings, weights: PathRewardWeights) -> None:
        self.batch = batch
        self.settings = settings
        self.weights = weights
        if settings.s_des_range[1] > batch.scaling.u_max:
            raise ValueError(f"s_des must not exceed u_max = {batch.scaling.u_max:g} m/s, got {settings.s_des!r}")
        c_max = batch.robot.frame.c_max
        self.random_paths = is_random_path_spec(path)
        self._spec = path
        if self.random_paths:
            probe = make_path(path, rng=np.random.default_rng(0), c_max=c_max)
            self.fixed_path: Path | None = None
        else:
            probe = make_path(path, c_max=c_max)
            self.fixed_path = probe
        n, act = batch.num_envs, batch.scaling.action_dim
        self.paths: list[Path] = [probe] * n
        self.tables = np.zeros((n, 0, 5))
        self.sizes = np.zeros(n, dtype=np.int64)
        self._load(np.arange(n), probe)  # every row at once: the same path
        self.preview = np.asarray(PREVIEW_DISTANCES)
        self.layout = path_layout(act)
        self.obs_dim = self.layout.size
        self.s_start = np.zeros(n)
        self.s_seen = np.zeros(n)
        self.s_true = np.zeros(n)
        self.time_budget = np.full(n, np.inf)
        self.s_des = np.full(n, settings.s_des_range[0])
        # the nearest point moves at most (1 + lateral / radius) <= 3 times the robot's speed: search that far
        window = 3.0 * batch.robot.max_speed * batch.step_seconds + 0.02
        values = {
            "u_max": batch.scaling.u_max,
            "step_seconds": batch.step_seconds,
            "lateral_limit": settings.lateral_limit,
            "cross_track_scale": 0.1,  # [m] the cross-track term's scale
            "search_window": window,
        }
        self._settings_vec = np.array([values[name] for name in SETTINGS])
        self._weights_vec = np.array([getattr(weights, t) for t in PATH_TERMS])
        self.obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self.term_values = np.zeros((n, len(PATH_TERMS)))
        self.reward = np.zeros(n)
        self.success = np.zeros(n, dtype=bool)
        self.failure = np.zeros(n, dtype=bool)
        self.out_of_time = np.zeros(n, dtype=bool)
        self.errors = np.zeros((n, 6))
        self._all_rows = np.ones(n, dtype=bool)

    def _load(self, index: int | NDArray[np.intp], path: Path) -> None:
        """Put ``path`` in row(s) ``index`` of the tables the kernel reads (grown if it is the longest yet)."""
        if path.length > MAX_PATH_LENGTH:
            raise ValueError(f"path must be at most {MAX_PATH_LENGTH:g} m long, got {path.length:.4g} m")
        table = path.table()
        if table.shape[0] > self.tables.shape[1]:
            grown = np.zeros((self.tables.shape[0], table.shape[0], 5))
            grown[:, : self.tables.shape[1]] = self.tables
            self.tables = grown
        self.tables[index, : table.shape[0]] = table
        self.sizes[index] = table.shape[0]
        for i in np.atleast_1d(index):
            self.paths[int(i)] = path

    # ------------------------------------------------------------------ spaces
    def observation_space(self) -> spaces.Space:
        robot, s = self.batch.robot, self.settings
        c_bound = 2.0 * robot.frame.deflection_stop / (robot.frame.length * math.cos(robot.frame.deflection_stop))
        reach = max(PREVIEW_DISTANCES) + s.lateral_limit + 1.0
        return self.layout.box(
            {
                "lateral_error": (-(s.lateral_limit + 1.0), s.lateral_limit + 1.0),
                "sin_heading_error": (-1.0, 1.0),
                "cos_heading_error": (-1.0, 1.0),
                "along_error": (-ALONG_ERROR_CLIP, ALONG_ERROR_CLIP),
                "arc_length": (0.0, MAX_PATH_LENGTH),
                "path_curvature": (-robot.frame.c_max, robot.frame.c_max),
                "preview": (-reach, reach),
                "speed": (-robot.max_speed, robot.max_speed),
                "curvature": (-c_bound, c_bound),
                "s_des": (0.0, self.batch.scaling.u_max),
                "previous_action": (-1.0, 1.0),
            }
        )

    # ------------------------------------------------------------------- reset
    def _draw_start_on(self, path: Path, rng: np.random.Generator) -> FloatArray:
        """At the path's start, offset sideways by up to ``start_lateral`` and turned by up to ``start_heading``."""
        lateral = rng.uniform(-self.settings.start_lateral, self.settings.start_lateral)
        heading = rng.uniform(-self.settings.start_heading, self.settings.start_heading)
        x, y, phi = path.pose_from_errors(0.0, lateral, heading)
        return np.array([x, y, phi])

    def reset_one(self, index: int, rng: np.random.Generator, options: dict[str, Any]) -> dict[str, Any]:
        """Start episode ``index`` (a new path first, if random); returns its reset info."""
        if self.random_paths:
            self._load(index, make_path(self._spec, rng=rng, c_max=self.batch.robot.frame.c_max))
        path = self.paths[index]
        pose = requested_start(options)
        if pose is not None:
            s0 = start_arc_length(path, pose, self.settings.lateral_limit)
        else:
            pose = self._draw_start_on(path, rng)
            s0 = 0.0
        self.batch.reset_robot(index, pose, rng)
        low, high = self.settings.s_des_range
        s_des = low if low == high else float(rng.uniform(low, high))
        self.s_des[index] = s_des
        self.s_start[index] = self.s_seen[index] = self.s_true[index] = s0
        self.time_budget[index] = 1.5 * (path.length - s0) / s_des + 10.0
        return {"path_length": path.length, "s_start": s0, "start_pose": pose, "s_des": s_des}

    # -------------------------------------------------------------------- step
    def _run(self, actions: FloatArray, previous: FloatArray, rows: NDArray[np.bool_], **out: Any) -> None:
        b = self.batch
        _path_kernel(
            b.state,
            self.tables,
            self.sizes,
            self.s_start,
            out.get("s_seen", self.s_seen),
            out.get("s_true", self.s_true),
            self.time_budget,
            self.s_des,
            actions,
            previous,
            b.observe_true,
            self._settings_vec,
            self._weights_vec,
            self.preview,
            out.get("obs", self.obs),
            out.get("terms", self.term_values),
            out.get("reward", self.reward),
            out.get("success", self.success),
            out.get("failure", self.failure),
            out.get("out_of_time", self.out_of_time),
            out.get("errors", self.errors),
            rows,
        )

    def evaluate(self, actions: FloatArray) -> None:
        """Fill the observation, reward and episode-end arrays after a step."""
        self._run(actions, self.batch.previous_action, self._all_rows)

    def observe_reset(self, indices: NDArray[np.intp]) -> None:
        """Observations of freshly reset robots ``indices``; other rows untouched."""
        zeros = np.zeros_like(self.batch.previous_action)
        scratch: dict[str, np.ndarray] = {
            "s_seen": self.s_seen.copy(),
            "s_true": self.s_true.copy(),
            "obs": np.empty_like(self.obs),
            "terms": np.empty_like(self.term_values),
            "reward": np.empty_like(self.reward),
            "success": np.empty_like(self.success),
            "failure": np.empty_like(self.failure),
            "out_of_time": np.empty_like(self.out_of_time),
            "errors": np.empty_like(self.errors),
        }
        self._run(zeros, zeros, rows_of(indices, self.batch.num_envs), **scratch)
        self.obs[indices] = scratch["obs"][indices]
        self.errors[indices] = scratch["errors"][indices]
        self.success[indices] = False
        self.failure[indices] = False
        self.out_of_time[indices] = False

    def observations(self) -> NDArray[np.float32]:
        return self.obs.copy()

    def truncated(self) -> NDArray[np.bool_]:
        return self.out_of_time & ~(self.success | self.failure)

    def step_info(self) -> dict[str, Any]:
        return {
            "lateral_error": self.errors[:, ERR_LATERAL].copy(),
            "heading_error": self.errors[:, ERR_HEADING].copy(),
            "along_error": self.errors[:, ERR_ALONG].copy(),
            "s": self.errors[:, ERR_S].copy(),
            "s_ref": self.errors[:, ERR_S_REF].copy(),
            "odometry_error": self.errors[:, ERR_ODOMETRY].copy(),
        }

    def render_extras(self, index: int) -> dict[str, Any]:
        path = self.paths[index]
        s = float(self.errors[index, ERR_S])
        xy = path.position(min(max(s, 0.0), path.length))
        # the whole path inside the middle 60 % of the view, so the view need not move
        half = max(2.0, float(max(np.ptp(path.x), np.ptp(path.y))) / 1.2 + 0.5)
        return {
            "path_xy": np.column_stack([path.x, path.y]),
            "reference_xy": (float(xy[0]), float(xy[1])),
            "view_half_width": half,
            "view_center": (0.5 * float(path.x.min() + path.x.max()), 0.5 * float(path.y.min() + path.y.max())),
        }


def _build(num_envs: int, **arguments: Any) -> tuple[RobotBatch, PathTask]:
    batch = RobotBatch.from_env_arguments(num_envs, arguments)
    weights = from_mapping(PathRewardWeights, arguments.pop("reward_weights"), "reward_weights")
    path = arguments.pop("path")
    return batch, PathTask(batch, path, PathSettings(**arguments), weights)


class CFRPathFollowEnv(CFRBaseEnv):
    """Follow a path at a desired speed with the compliant-framed robot, knowing only its encoders.

    ## Description
    The robot of ``CFRParking-v1`` (two axles, a bending frame, ``|c| <= c_max`` = 2.91 1/m,
    motor wheel loops at 1 kHz, odometry from quantised encoders) must follow a path at the
    desired speed ``s_des`` from an offset start. Paths: ``"line"`` (5 m), ``"sine"`` (amplitude
    0.25 m, wavelength 3 m, 6 m along), ``"circle"`` (radius 1 m, one lap), ``"random"`` (a new
    seeded smooth 6 m path at every reset, |curvature| <= 0.6 c_max; ``{"type": "random",
    "length": 3}`` sets the draw's options), a dict such as
    ``{"type": "waypoints", "points": [[x, y], ...]}`` (a cubic spline) or a ``cfr_gym.paths.Path``,
    at most 100 m long (the arc-length observation's bound, the same for every path).
    ``s_des`` may be a ``(low, high)`` range, drawn at every reset (the observation carries it).

    ## Action Space
    As ``CFRParking-v1``: ``Box(-1, 1, (2,))`` = (u / u_max, c / c_max), or four wheel speeds with
    ``action_mode="wheels"``; see ``env.unwrapped.action_scaling``.

    ## Observation Space
    ``Box(float32)`` from odometry (the true pose with ``observe_true_pose=True``); "the path
    point" is the point nearest the robot, searched near the previous one (within 3 x the
    distance the robot can cover in a step), so progress never jumps where a path crosses itself:

    {observation_table}

    The episode's path, a ``cfr_gym.paths.Path``, is ``env.unwrapped.episode_path`` (the vector
    env: ``current_path(i)``; ``path.to_dict()`` describes it); with it,
    ``path.pose_from_errors(s, lateral, heading_error)`` recovers the odometry pose from the
    observation, as the thesis controller needs. The info carries its length (``path_length``).

    ## Rewards
    Named, weighted terms (``reward_weights``: a dict or ``PathRewardWeights``), each weighted
    value in ``info["reward/<term>"]``; errors from the true pose:

    | term | value | default weight |
    |---|---|---|
    | progress | min((s - s_prev) / (s_des dt), 1): 1 on schedule, nothing more for going faster | 0.1 |
    | cross_track | -abs(lateral error) / 0.1 m | 0.1 |
    | heading | -abs(heading error) / pi | 0.05 |
    | speed | -abs(u - s_des) / u_max | 0.1 |
    | traction | -(peak traction usage of the step) | 0.005 |
    | smoothness | -mean squared change of the action | 0.005 |
    | success | 1 at the path's end | 10 |
    | failure | -1 when the distance from the path passes lateral_limit | 10 |

    {cost_section}

    ## Starting State
    At rest at the path's start, offset sideways by up to ``start_lateral`` (0.2 m) and turned by
    up to ``start_heading`` (0.4 rad), uniformly; or ``options={"start_pose": [x, y, phi]}``
    (within ``lateral_limit`` of the path's nearest point, else ``ValueError``; s then starts where
    the path passes nearest, the earliest such place the start heading does not face away from, so
    a start just behind a closed path's start begins its lap and a start at a crossing takes the
    branch it faces).

    ## Episode End
    Terminated in success when the true nearest point is within 2 cm of the path's end, or in
    failure when the true distance from the path (to its nearest point; beyond either end of the
    path that is the distance to the end, not the lateral error) exceeds ``lateral_limit`` (0.5 m). Truncated when the
    episode's time budget, 1.5 x (remaining length / s_des) + 10 s, runs out (the default paths
    at 0.1 m/s: 85-110 s), and by the registered limit of 2400 steps (120 s at 20 Hz; pass
    ``max_episode_steps`` for slower speeds).
    After ``terminated``, ``step()`` raises ``gymnasium.error.ResetNeeded`` until ``reset()``
    (stepping on would pay the terminal reward again).

    ## Arguments
    ``gym.make("CFRPathFollow-v1", path="line", s_des=0.1, lateral_limit=0.5, start_lateral=0.2,
    start_heading=0.4, render_mode=None, control_hz=20, action_mode="motion", u_max=0.3,
    observe_true_pose=False, robot=None, randomisation=None, reward_weights=None, sim_config=None)``.

    ## Version History
    * v0: initial version.
    """

    def __init__(
        self,
        path: Any = "line",
        s_des: float = 0.1,
        lateral_limit: float = 0.5,
        start_lateral: float = 0.2,
        start_heading: float = 0.4,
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
            "path": path,
            "s_des": s_des,
            "lateral_limit": lateral_limit,
            "start_lateral": start_lateral,
            "start_heading": start_heading,
            "control_hz": control_hz,
            "action_mode": action_mode,
            "u_max": u_max,
            "observe_true_pose": observe_true_pose,
            "robot": robot,
            "randomisation": randomisation,
            "reward_weights": reward_weights,
            "sim_config": sim_config,
        }
        batch, task = _build(1, **arguments)
        super().__init__(batch, task, render_mode)

    @property
    def path(self) -> Path | None:
        """The env's fixed path, published for policies; None with ``path="random"`` (see :attr:`episode_path`)."""
        return self._task.fixed_path  # type: ignore[attr-defined]

    @property
    def episode_path(self) -> Path:
        """The path of the current episode (a new one at every reset with ``path="random"``); for policies."""
        return _current_path(self, 0)

    def current_path(self, index: int = 0) -> Path:
        """The path of the current episode; ``index`` must be 0 (the vector env's method takes any sub-env)."""
        return _current_path(self, index)


def _current_path(env: Any, index: int) -> Path:
    path: Path = episode_item(env, env._task.paths, index, "path")
    return path


CFRPathFollowEnv.__doc__ = document_cost(document_observation(CFRPathFollowEnv.__doc__, path_layout()))


class CFRPathFollowVectorEnv(CFRBaseVectorEnv):
    """``num_envs`` CFRPathFollow-v1 robots on one batched simulator; arguments as :class:`CFRPathFollowEnv`."""

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = PATH_FOLLOWING.max_episode_steps,
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        options = env_arguments(CFRPathFollowEnv, kwargs)
        render_mode = options.pop("render_mode")
        batch, task = _build(check_num_envs(num_envs), **options)
        super().__init__(num_envs, batch, task, max_episode_steps, render_mode, autoreset_mode)

    @property
    def path(self) -> Path | None:
        """The env's fixed path, published for policies; None with ``path="random"`` (see :meth:`current_path`)."""
        return self._task.fixed_path  # type: ignore[attr-defined]

    def current_path(self, index: int = 0) -> Path:
        """The path of sub-env ``index``'s current episode (published for policies)."""
        return _current_path(self, index)


#: what the kernels above inline from other modules: a change there must recompile them
_INLINED_SOURCES = readers.source_fingerprint(angles, kernel_tools)


@nb.njit(cache=True)
def _compiled_sources() -> int:
    return _INLINED_SOURCES


readers.discard_stale_kernels(__name__, _compiled_sources, _INLINED_SOURCES)
