"""The two front-ends over one batch: ``gymnasium.Env`` (N = 1) and the native vector env.

Both drive the same :class:`~cfr_gym.envs.robot_batch.RobotBatch` and task object, so a vector env of
N robots equals N single envs step for step (same seeds, same numbers, bit for bit).
"""

from __future__ import annotations

import inspect
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import error, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from cfr_gym.envs.observations import ObservationLayout
from cfr_gym.envs.robot_batch import ActionScaling, RobotBatch
from cfr_gym.model.angles import wrap_angle
from cfr_gym.model.parameters import RobotParams

FloatArray = NDArray[np.float64]
RENDER_MODES = ("human", "rgb_array")
RESET_OPTIONS = ("start_pose",)
TRAIL_LENGTH = 2000
#: [rad] the largest |heading| a start or goal pose may give: beyond it a float64 angle keeps too
#: few digits below the turn (at 1e13 rad a whole step of turning rounds away)
MAX_HEADING = 1e6


class Task:
    """What a task provides to the front-ends; every array has the batch as its first axis.

    Subclasses set ``terms`` (reward term names), ``obs_dim`` and the arrays ``obs``, ``reward``,
    ``success``, ``failure``, ``term_values`` (weighted), filled by :meth:`evaluate`.
    """

    terms: tuple[str, ...] = ()
    batch: RobotBatch
    layout: ObservationLayout
    obs: NDArray[np.float32]
    reward: FloatArray
    success: NDArray[np.bool_]
    failure: NDArray[np.bool_]
    term_values: FloatArray

    def observation_space(self) -> spaces.Space:
        raise NotImplementedError

    def reset_one(self, index: int, rng: np.random.Generator, options: dict[str, Any]) -> dict[str, Any]:
        raise NotImplementedError

    def evaluate(self, actions: FloatArray) -> None:
        raise NotImplementedError

    def observe_reset(self, indices: NDArray[np.intp]) -> None:
        raise NotImplementedError

    def observations(self) -> Any:
        raise NotImplementedError

    def step_info(self) -> dict[str, Any]:
        raise NotImplementedError

    def render_extras(self, index: int) -> dict[str, Any]:
        raise NotImplementedError

    def truncated(self) -> NDArray[np.bool_]:
        """Task-level truncation (e.g. a path's time budget); none by default."""
        return np.zeros(self.batch.num_envs, dtype=bool)


def check_heading(phi: float, name: str) -> float:
    """``phi`` [rad] as a float; ``|phi| > MAX_HEADING`` (or NaN) raises ``ValueError`` naming ``name``."""
    if not abs(phi) <= MAX_HEADING:
        raise ValueError(f"{name} must lie within [-{MAX_HEADING:g}, {MAX_HEADING:g}] rad, got {float(phi)!r}")
    return float(phi)


def wrapped_heading(phi: float, name: str) -> float:
    """``phi`` [rad] wrapped to (-pi, pi] after :func:`check_heading`."""
    return float(wrap_angle(check_heading(phi, name)))


def requested_start(options: dict[str, Any]) -> FloatArray | None:
    """``options["start_pose"]`` as a validated ``(x [m], y [m], phi [rad])``, or None when not given.

    phi is wrapped to (-pi, pi]; beyond ``MAX_HEADING`` it raises ``ValueError``.
    """
    if options.get("start_pose") is None:
        return None
    try:
        pose = np.asarray(options["start_pose"], dtype=np.float64)
    except (TypeError, ValueError):
        pose = None
    if pose is None or pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise ValueError(
            f"options['start_pose'] must be three finite numbers (x [m], y [m], phi [rad]), "
            f"got {options['start_pose']!r}"
        )
    pose[2] = wrapped_heading(pose[2], "options['start_pose'] phi")
    return pose


def check_options(options: dict[str, Any] | None, allowed: tuple[str, ...] = RESET_OPTIONS) -> dict[str, Any]:
    """Reset options as a dict; an unknown key raises ``ValueError`` naming it."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"options must be a dict, got {type(options).__name__}")
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; allowed: {list(allowed)}")
    return options


def env_arguments(env_cls: type, kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` bound to the single env's signature, defaults filled in (an unknown name raises ``TypeError``).

    The vector envs take exactly the single env's keyword arguments; binding them here keeps one
    documented signature per env instead of two copies.
    """
    bound = inspect.signature(env_cls.__init__).bind(None, **kwargs)
    bound.apply_defaults()
    arguments = dict(bound.arguments)
    arguments.pop("self")
    return arguments


def check_num_envs(num_envs: Any) -> int:
    """``num_envs`` as an int >= 1, else ``ValueError``."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return num_envs


def check_render_mode(render_mode: str | None) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be None or one of {RENDER_MODES}, got {render_mode!r}")
    return render_mode


class PublishedFacts:
    """What every cfr-gym env publishes for policies (the single env and the vector env alike)."""

    _batch: RobotBatch

    @property
    def action_scaling(self) -> ActionScaling:
        """How actions map to (u, c) or wheel speeds; for policies."""
        return self._batch.scaling

    @property
    def control_hz(self) -> int:
        """Policy rate [Hz]."""
        return self._batch.control_hz

    @property
    def step_seconds(self) -> float:
        """Duration of one step [s]."""
        return self._batch.step_seconds

    @property
    def observation_layout(self) -> ObservationLayout:
        """The observation's named entries: ``layout.index("x")`` is where x sits; for policies."""
        return self._task.layout


class CFRBaseEnv(PublishedFacts, gym.Env):
    """One robot: a batch of one behind the Gymnasium API. Concrete envs document themselves."""

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20}  # noqa: RUF012

    def __init__(self, batch: RobotBatch, task: Task, render_mode: str | None) -> None:
        self._batch = batch
        self._task = task
        self.render_mode = check_render_mode(render_mode)
        self.metadata = {**self.metadata, "render_fps": batch.control_hz}
        self.observation_space = task.observation_space()
        self.action_space = spaces.Box(-1.0, 1.0, (batch.scaling.action_dim,), dtype=np.float32)
        self._needs_reset = True
        self._ended = False  # the episode terminated: step() needs a reset() first
        self._renderer: Any = None
        self._view: tuple[float, float] | None = None  # where the picture is centred; None: the task's home view
        self._trail: deque[tuple[float, float]] = deque(maxlen=TRAIL_LENGTH)

    @property
    def robot_params(self) -> RobotParams:
        """The robot's parameters (of this episode, if randomised)."""
        return self._batch.robots[0]

    # --------------------------------------------------------------- the API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        info = self._task.reset_one(0, self.np_random, check_options(options))
        self._task.observe_reset(np.array([0]))
        self._needs_reset = False
        self._ended = False
        self._view = None
        self._trail.clear()
        self._record_trail()
        info.update(self._facts_of_first())
        return self._first(self._task.observations()), info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise error.ResetNeeded("call reset() before step()")
        if self._ended:
            # stepping on would pay the terminal reward (the +100 of a parking success) again every step
            raise error.ResetNeeded("the episode has terminated: call reset() before step()")
        task, batch = self._task, self._batch
        actions = batch.validate_actions(action)
        batch.apply(actions)
        task.evaluate(actions)
        batch.previous_action[:] = actions
        terminated = bool(task.success[0] or task.failure[0])
        truncated = bool(task.truncated()[0])
        self._ended = terminated
        info = self._facts_of_first()
        info["reward_terms"] = {name: float(task.term_values[0, k]) for k, name in enumerate(task.terms)}
        self._record_trail()
        if self.render_mode == "human":
            self.render()
        return self._first(task.observations()), float(task.reward[0]), terminated, truncated, info

    def _facts_of_first(self) -> dict[str, Any]:
        info: dict[str, Any] = {"is_success": bool(self._task.success[0])}
        for key, values in self._batch.common_info().items():
            info[key] = values[0]
        for key, values in self._task.step_info().items():
            info[key] = values[0]
        return info

    @staticmethod
    def _first(obs: Any) -> Any:
        if isinstance(obs, dict):
            return {k: v[0] for k, v in obs.items()}
        return obs[0]

    def _record_trail(self) -> None:
        x, y, _ = self._batch.sim.true_pose[0]
        self._trail.append((float(x), float(y)))

    # ----------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        """Everything but the renderer (it holds pygame, a module): pickle and deepcopy work in any state.

        The copy draws with a renderer of its own, made on its first ``render()``.
        """
        state = self.__dict__.copy()
        state["_renderer"] = None
        return state

    # ------------------------------------------------------------- rendering
    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from cfr_gym.envs.rendering import Renderer, RenderScene, follow_view

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, render_fps=self._batch.control_hz)
        sim = self._batch.sim
        pose = (float(sim.true_pose[0, 0]), float(sim.true_pose[0, 1]), float(sim.true_pose[0, 2]))
        extras = self._task.render_extras(0)
        half = extras.pop("view_half_width", 3.5)
        home = extras.pop("view_center", (0.0, 0.0))
        self._view = follow_view(pose[:2], home if self._view is None else self._view, half)
        deflection = sim.deflection[0]
        odometry = sim.odometry_pose[0]
        scene = RenderScene(
            pose=pose,
            deflection=(float(deflection[0]), float(deflection[1])),
            frame=self.robot_params.frame,
            odometry_pose=(float(odometry[0]), float(odometry[1]), float(odometry[2])),
            trail_xy=np.array(self._trail),
            text=(
                f"t = {sim.time[0]:.2f} s",
                f"u = {sim.measured_speed[0]:.3f} m/s",
                f"c = {sim.measured_curvature[0]:.2f} 1/m",
            ),
            view_center=self._view,
            view_half_width=half,
            **extras,
        )
        return self._renderer.render(scene)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _seeds(seed: int | list[int | None] | None, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, int | np.integer):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be None, an int or a list of {n} seeds, got {len(seeds)}")
    return seeds


def batch_info(facts: dict[str, Any]) -> dict[str, Any]:
    """Gymnasium's vector-env info layout: every key with a ``_key`` mask (all True here)."""
    info: dict[str, Any] = {}
    for key, value in facts.items():
        if isinstance(value, dict):
            value = batch_info(value)
            mask = next(iter(value.values())) if value else np.zeros(0, dtype=bool)
            n = len(mask) if not isinstance(mask, dict) else 0
            info[key] = value
            info[f"_{key}"] = np.ones(n, dtype=bool)
        else:
            info[key] = value
            info[f"_{key}"] = np.ones(len(value), dtype=bool)
    return info


class CFRBaseVectorEnv(PublishedFacts, VectorEnv):
    """N robots on one batched simulator, with NEXT_STEP autoreset and its own time limit.

    After an episode ends (terminated or truncated), the next ``step`` resets that sub-env,
    ignores its action and returns its first observation with reward 0 (Gymnasium's NEXT_STEP).
    Sub-env ``i`` seeded with ``seed + i`` equals a single env reset with that seed.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self, num_envs: int, batch: RobotBatch, task: Task, max_episode_steps: int | None, render_mode: str | None
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode of a vector env must be None or 'rgb_array', got {render_mode!r}")
        if max_episode_steps is not None and (not isinstance(max_episode_steps, int) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}")
        self.num_envs = num_envs
        self._batch = batch
        self._task = task
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": batch.control_hz}
        self.max_episode_steps = max_episode_steps
        self.single_observation_space = task.observation_space()
        self.single_action_space = spaces.Box(-1.0, 1.0, (batch.scaling.action_dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._needs_reset = True

    @property
    def robot_params(self) -> RobotParams:
        """The nominal robot parameters."""
        return self._batch.robot

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        opts = check_options(options)
        if seed is not None or self._needs_reset:
            self._rngs = [seeding.np_random(s)[0] for s in _seeds(seed, self.num_envs)]
        infos = [self._task.reset_one(i, self._rngs[i], opts) for i in range(self.num_envs)]
        everyone = np.arange(self.num_envs)
        self._task.observe_reset(everyone)
        self._elapsed[:] = 0
        self._autoreset[:] = False
        self._needs_reset = False
        facts = self._facts()
        for key in infos[0]:
            facts[key] = np.array([info[key] for info in infos])
        return self._task.observations(), batch_info(facts)

    def step(self, actions: Any) -> tuple[Any, FloatArray, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if self._needs_reset:
            raise error.ResetNeeded("call reset() before step()")
        task = self._task
        restart = self._autoreset.copy()
        terminated, truncated = self.advance(actions)
        reward = task.reward.copy()
        if restart.any():
            indices = np.flatnonzero(restart)
            self.restart(indices)
            terminated[indices] = False
            truncated[indices] = False
            reward[indices] = 0.0
        self._autoreset = terminated | truncated
        facts = self._facts()
        facts["reward_terms"] = {name: task.term_values[:, k].copy() for k, name in enumerate(task.terms)}
        return task.observations(), reward, terminated, truncated, batch_info(facts)

    def advance(self, actions: Any) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Validate and apply ``actions``, evaluate the task; returns ``(terminated, truncated)`` per sub-env.

        Shared by this env's NEXT_STEP autoreset and the SB3 adapter's same-step autoreset.
        """
        task, batch = self._task, self._batch
        acts = batch.validate_actions(actions)
        batch.apply(acts)
        task.evaluate(acts)
        batch.previous_action[:] = acts
        self._elapsed += 1
        terminated = task.success | task.failure
        truncated = task.truncated()
        if self.max_episode_steps is not None:
            truncated = truncated | (self._elapsed >= self.max_episode_steps)
        return terminated, truncated

    def restart(self, indices: NDArray[np.intp]) -> None:
        """Start new episodes in sub-envs ``indices`` (their own generators, no options)."""
        for i in indices:
            self._task.reset_one(int(i), self._rngs[i], {})
        self._task.observe_reset(indices)
        self._elapsed[indices] = 0

    def current_observations(self) -> Any:
        """The observations of the last step or reset, ``(N, ...)``."""
        return self._task.observations()

    def current_rewards(self) -> FloatArray:
        """The rewards of the last step, ``(N,)``."""
        return self._task.reward.copy()

    def current_success(self) -> NDArray[np.bool_]:
        """Whether each sub-env's last step met its success condition, ``(N,)``."""
        return self._task.success.copy()

    def _facts(self) -> dict[str, Any]:
        facts: dict[str, Any] = {"is_success": self._task.success.copy()}
        facts.update(self._batch.common_info())
        facts.update(self._task.step_info())
        return facts

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        raise NotImplementedError("render the single env (gym.make) to watch an episode")
