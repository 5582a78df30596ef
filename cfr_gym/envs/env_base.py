"""One batched stepper and its two front-ends: ``gymnasium.Env`` (N = 1) and the native vector env.

:class:`Stepper` steps and resets a :class:`~cfr_gym.envs.robot_batch.RobotBatch` and its task
object; the single env is an N = 1 adapter over it and the vector env the N-robot one, so a
vector env of N robots equals N single envs step for step (same seeds, same numbers, bit for bit).
"""

from __future__ import annotations

import inspect
import math
from collections import deque
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import error, spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from cfr_gym.envs.config import real_numbers
from cfr_gym.envs.observations import ObservationLayout
from cfr_gym.envs.robot_batch import ActionScaling, RobotBatch
from cfr_gym.model.angles import wrap_angle
from cfr_gym.model.parameters import RobotParams

FloatArray = NDArray[np.float64]
RENDER_MODES = ("human", "rgb_array")
RESET_OPTIONS = ("start_pose",)
TRAIL_LENGTH = 2000
REWARD_KEY_PREFIX = "reward/"
"""Each weighted reward term ``name`` is reported as ``info["reward/" + name]``."""
COST_KEY = "cost"
"""The step's safety cost, ``info["cost"]`` (Safety-Gymnasium's key): see :func:`traction_cost`."""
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
        """Start episode ``index``; returns the facts that hold for the whole episode (numbers or arrays only)."""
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

    def terminal(self) -> NDArray[np.bool_]:
        """Which robots' episodes ended in a terminal state after the step: success or failure by default."""
        return self.success | self.failure

    def truncated(self) -> NDArray[np.bool_]:
        """Task-level truncation (e.g. a path's time budget); none by default."""
        return np.zeros(self.batch.num_envs, dtype=bool)


def check_heading(phi: float, name: str) -> float:
    """``phi`` [rad] as a float; ``|phi| > MAX_HEADING`` (or NaN) raises ``ValueError`` naming ``name``."""
    if not abs(phi) <= MAX_HEADING:
        raise ValueError(f"{name} must lie within [-{MAX_HEADING:g}, {MAX_HEADING:g}] rad, got {float(phi)!r}")
    return float(phi)


def wrapped_heading(phi: float, name: str) -> float:
    """``phi`` [rad] wrapped to (-pi, pi] after :func:`check_heading` (a heading already there is kept exactly)."""
    value = float(check_heading(phi, name))
    return value if -math.pi < value <= math.pi else float(wrap_angle(value))


def requested_start(options: dict[str, Any]) -> FloatArray | None:
    """``options["start_pose"]`` as a validated ``(x [m], y [m], phi [rad])``, or None when not given.

    phi is wrapped to (-pi, pi]; beyond ``MAX_HEADING`` it raises ``ValueError``.
    """
    if options.get("start_pose") is None:
        return None
    start = options["start_pose"]
    meaning = "three finite numbers (x [m], y [m], phi [rad])"
    if isinstance(start, np.ma.MaskedArray):  # a masked entry holds no value
        raise ValueError(f"options['start_pose'] must be {meaning}, not a masked array, got {start!r}")
    pose = np.array(real_numbers(start, "options['start_pose']", 3, meaning))  # bools and strings refused
    pose[2] = wrapped_heading(pose[2], "options['start_pose'] phi")
    return pose


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """A reset seed as a Python int (NumPy integers accepted), or None; bools, floats, strings refused."""
    if seed is None:
        return None
    if isinstance(seed, bool | np.bool_) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"{name} must be None or an integer >= 0, got {seed!r} ({type(seed).__name__})")
    return int(seed)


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


def env_arguments(env_cls: type[Any], kwargs: dict[str, Any]) -> dict[str, Any]:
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


def episode_item(env: Any, items: list[Any], index: Any, what: str) -> Any:
    """Sub-env ``index``'s episode object among ``items`` (its path, its reference), for policies.

    Before the first reset it raises ``gymnasium.error.ResetNeeded``; an index that is not an
    integer in ``[0, len(items) - 1]`` raises ``ValueError`` naming the range.
    """
    if env._needs_reset:
        raise error.ResetNeeded(f"call reset() before asking for the episode's {what}")
    if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < len(items):
        raise ValueError(f"index must be an integer in [0, {len(items) - 1}], got {index!r}")
    return items[int(index)]


class EpisodeFacts:
    """What each robot's current episode was started with (start pose, goal, path length...), ``(N, ...)`` arrays.

    Filled from the task's ``reset_one`` return value and reported in every reset and step info,
    so the two have one key set.
    """

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs
        self.arrays: dict[str, np.ndarray] = {}

    def record(self, index: int, facts: dict[str, Any]) -> None:
        for key, value in facts.items():
            value = np.asarray(value)
            if value.dtype == object:
                raise TypeError(f"episode fact {key!r} must be numeric, got {type(facts[key]).__name__}")
            if key not in self.arrays:
                self.arrays[key] = np.zeros((self.num_envs, *value.shape), dtype=value.dtype)
            self.arrays[key][index] = value


def traction_cost(traction_usage: Any) -> FloatArray:
    """The safety cost of each robot's step: 1.0 where any wheel asked more than mu N, else 0.0.

    ``traction_usage`` is the step's peak traction demand per wheel over mu N, ``(..., 4)``; the
    cost is its step-resolution time above grip: a step counts whole when the demand exceeded
    mu N in any of its physics ticks (the simulator keeps the step's peak, not a tick count).
    Summed over an episode and multiplied by the step length [s] it is the benchmark's
    ``time_above_friction`` (its "above mu N [s]" column). Safety-Gymnasium's convention (a 0/1
    indicator of the constraint's violation), never NaN (a non-finite state raises in the
    simulator first). Returns float64 of shape ``(...)``.
    """
    usage = np.asarray(traction_usage, dtype=np.float64)
    return (usage.max(axis=-1) > 1.0).astype(np.float64)


COST_SECTION = """## Cost
``info["cost"]`` (float64, Safety-Gymnasium's key and convention) is the step's time above grip:
1.0 when any wheel asked more than mu N in any physics tick of the step (``traction_usage`` > 1),
else 0.0; 0 at a reset, never NaN. It is not part of the reward. The summed cost of an episode
times ``step_seconds`` is the benchmark's "above mu N [s]" (``time_above_friction``); the vector
envs report it as an ``(N,)`` array. ``cfr_gym.agents.constrained`` trains against a budget on it."""


def document_cost(docstring: str | None) -> str:
    """``docstring`` with its ``{cost_section}`` placeholder replaced by :data:`COST_SECTION`."""
    if docstring is None or "{cost_section}" not in docstring:
        raise ValueError("the env docstring needs a {cost_section} placeholder")
    return docstring.replace("{cost_section}", COST_SECTION.replace("\n", "\n    "))


def info_arrays(task: Task, episode: EpisodeFacts) -> dict[str, np.ndarray]:
    """The info of every robot as fresh ``(N, ...)`` numpy arrays; reset and step share this key set.

    ``is_success`` (bool), the simulator's readings, the step's safety ``cost``
    (:func:`traction_cost`, 0 at a reset), the task's errors, the episode's facts and each weighted
    reward term as ``reward/<term>`` (0 at a reset).
    """
    facts: dict[str, np.ndarray] = {"is_success": task.success.copy()}
    facts.update(task.batch.common_info())  # fresh arrays already
    facts[COST_KEY] = traction_cost(facts["traction_usage"])
    facts.update(task.step_info())
    for key, values in episode.arrays.items():
        facts[key] = values.copy()
    for k, name in enumerate(task.terms):
        facts[REWARD_KEY_PREFIX + name] = task.term_values[:, k].copy()
    return facts


def info_row(task: Task, episode: EpisodeFacts, index: int) -> dict[str, Any]:
    """Robot ``index``'s info, equal to ``row_of(info_arrays(task, episode), index)`` key for key and bit for bit.

    Built from that robot's rows alone: the single env's path, where copying every ``(N, ...)``
    array first and then taking one row cost more than the physics of the step.
    """
    facts: dict[str, Any] = {"is_success": np.array(task.success[index])}
    facts.update(task.batch.common_info_row(index))
    facts[COST_KEY] = np.float64(1.0 if facts["traction_usage"].max() > 1.0 else 0.0)  # traction_cost's test
    for key, values in task.step_info().items():
        facts[key] = _plain(values[index])
    for key, values in episode.arrays.items():
        value = values[index]
        facts[key] = value.copy() if isinstance(value, np.ndarray) else _plain(value)
    terms = task.term_values[index]
    for k, name in enumerate(task.terms):
        facts[REWARD_KEY_PREFIX + name] = terms[k]
    return facts


def clear_step_outputs(task: Task, indices: NDArray[np.intp]) -> None:
    """A freshly reset robot has earned nothing yet: reward and reward terms 0 in rows ``indices``.

    The kernels only write these arrays (they never read them back), so zeroing rows is safe.
    """
    task.term_values[indices] = 0.0
    task.reward[indices] = 0.0


def row_of(info: dict[str, np.ndarray], index: int) -> dict[str, Any]:
    """Robot ``index``'s info from ``(N, ...)`` arrays: ``np.float64`` scalars and arrays.

    A flag (``is_success``) becomes a 0-d bool array, not an ``np.bool_`` scalar: Gymnasium's
    ``NumpyToTorch`` has no conversion for ``np.bool_``, and its Sync/AsyncVectorEnv batch it into
    an object array (``np.bool_`` is no ``np.number``); a 0-d array converts and batches as bool.
    """
    return {key: _plain(values[index]) for key, values in info.items()}


def _plain(value: Any) -> Any:
    return np.array(value) if isinstance(value, np.bool_) else value


class StepOutput(NamedTuple):
    """What one batched step returns besides the task's arrays: how each robot's episode stands."""

    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]


class Stepper:
    """N robots and their task, stepped and reset together: the one place a step and a reset happen.

    Both front-ends (the ``gymnasium.Env``, N = 1, and the native vector env) drive one; the
    single env adds Gymnasium's single-episode rules, the vector env its time limit and autoreset
    modes. So a vector env of N robots equals N single envs step for step, infos included.
    """

    def __init__(self, batch: RobotBatch, task: Task) -> None:
        self.batch = batch
        self.task = task
        self.num_envs = batch.num_envs
        self.episode = EpisodeFacts(batch.num_envs)
        self.elapsed = np.zeros(batch.num_envs, dtype=np.int64)

    def start(self, indices: NDArray[np.intp], rngs: Any, options: list[dict[str, Any]]) -> None:
        """Start new episodes in robots ``indices``: robot ``i`` draws from ``rngs[i]`` with ``options[i]``."""
        task = self.task
        for i in indices:
            self.episode.record(int(i), task.reset_one(int(i), rngs[i], options[i]))
        task.observe_reset(indices)
        clear_step_outputs(task, indices)
        self.elapsed[indices] = 0

    def step(self, actions: Any) -> StepOutput:
        """Validate and apply ``actions``, advance the physics, evaluate the task (its arrays hold the results)."""
        task, batch = self.task, self.batch
        checked = batch.validate_actions(actions)
        batch.apply(checked)
        task.evaluate(checked)
        batch.previous_action[:] = checked
        self.elapsed += 1
        return StepOutput(task.terminal(), task.truncated())

    def observations(self) -> Any:
        """Every robot's observation after the last step or start, ``(N, ...)``."""
        return self.task.observations()

    def info(self) -> dict[str, np.ndarray]:
        """Every robot's info as ``(N, ...)`` arrays (:func:`info_arrays`)."""
        return info_arrays(self.task, self.episode)

    def true_position(self, index: int) -> tuple[float, float]:
        """Robot ``index``'s true (x [m], y [m]), for the rendered trail."""
        pose = self.batch.sim.true_pose
        return float(pose[index, 0]), float(pose[index, 1])


class PublishedFacts:
    """What every cfr-gym env publishes for policies (the single env and the vector env alike)."""

    _batch: RobotBatch
    _task: Task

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

    @property
    def chord_feedforward(self) -> bool:
        """Whether the set-points carry the chord feedforward (``SimConfig.chord_feedforward``); for policies."""
        return bool(self._batch.sim.config.chord_feedforward)


class CFRBaseEnv(PublishedFacts, gym.Env):
    """One robot: a batch of one behind the Gymnasium API. Concrete envs document themselves."""

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20}  # noqa: RUF012

    def __init__(self, batch: RobotBatch, task: Task, render_mode: str | None) -> None:
        self._batch = batch
        self._task = task
        self._stepper = Stepper(batch, task)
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
        super().reset(seed=check_seed(seed))
        self._stepper.start(np.array([0]), [self.np_random], [check_options(options)])
        self._needs_reset = False
        self._ended = False
        self._view = None
        self._trail.clear()
        self._record_trail()
        return self._first(self._stepper.observations()), self._info_of_first()

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise error.ResetNeeded("call reset() before step()")
        if self._ended:
            # stepping on would pay the terminal reward (the +100 of a parking success) again every step
            raise error.ResetNeeded("the episode has terminated: call reset() before step()")
        ends = self._stepper.step(action)
        terminated, truncated = bool(ends.terminated[0]), bool(ends.truncated[0])
        self._ended = terminated
        info = self._info_of_first()
        self._record_trail()
        if self.render_mode == "human":
            self.render()
        return self._first(self._stepper.observations()), float(self._task.reward[0]), terminated, truncated, info

    def _info_of_first(self) -> dict[str, Any]:
        """The info (reset and step alike): numpy scalars and arrays, see docs/environments.md."""
        return info_row(self._task, self._stepper.episode, 0)

    @staticmethod
    def _first(obs: Any) -> Any:
        if isinstance(obs, dict):
            return {k: v[0] for k, v in obs.items()}
        return obs[0]

    def _record_trail(self) -> None:
        self._trail.append(self._stepper.true_position(0))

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
        if self._needs_reset and self.render_mode is not None:
            raise error.ResetNeeded("call reset() before render()")
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from cfr_gym.envs.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer(self.render_mode, render_fps=self._batch.control_hz)
        scene, self._view = robot_scene(self._batch, self._task, 0, self._trail, self._view)
        return self._renderer.render(scene)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _seeds(seed: int | list[int | None] | None, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool | np.bool_):
        first = check_seed(seed)
        return [int(first) + i for i in range(n)]  # type: ignore[arg-type]
    if not isinstance(seed, list | tuple | np.ndarray):
        raise ValueError(f"seed must be None, an integer >= 0 or a list of {n} seeds, got {seed!r}")
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be None, an int or a list of {n} seeds, got {len(seeds)}")
    return [check_seed(s, f"seed[{i}]") for i, s in enumerate(seeds)]


def batch_info(facts: dict[str, np.ndarray], mask: NDArray[np.bool_] | None = None) -> dict[str, np.ndarray]:
    """Gymnasium's vector-env info layout: every key with a ``_key`` mask.

    ``mask`` (default all True) says which sub-envs report; the rows of the others are zero, as
    ``gymnasium.vector.SyncVectorEnv`` leaves them.
    """
    info: dict[str, np.ndarray] = {}
    for key, values in facts.items():
        if mask is None:
            info[key] = values
            info[f"_{key}"] = np.ones(len(values), dtype=bool)
        else:
            masked = values.copy()
            masked[~mask] = 0
            info[key] = masked
            info[f"_{key}"] = mask.copy()
    return info


def check_autoreset_mode(mode: Any) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode`` (the enum, its value such as ``"SameStep"`` or its name ``"SAME_STEP"``)."""
    if isinstance(mode, AutoresetMode):
        return mode
    if isinstance(mode, str):
        if mode in AutoresetMode.__members__:
            return AutoresetMode[mode]
        try:
            return AutoresetMode(mode)
        except ValueError:
            pass
    allowed = [m.name for m in AutoresetMode]
    raise ValueError(f"autoreset_mode must be a gymnasium.vector.AutoresetMode, one of {allowed}, got {mode!r}")


def check_reset_mask(mask: Any, num_envs: int) -> NDArray[np.bool_]:
    """``options["reset_mask"]`` as Gymnasium defines it: a bool array of shape ``(num_envs,)``, some True."""
    if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (num_envs,):
        shape = getattr(mask, "shape", None)
        raise ValueError(
            f"options['reset_mask'] must be a numpy bool array of shape ({num_envs},), "
            f"got {type(mask).__name__} of shape {shape} and dtype {getattr(mask, 'dtype', None)}"
        )
    if not mask.any():
        raise ValueError("options['reset_mask'] must have at least one True entry")
    return mask.copy()


class StepResult(NamedTuple):
    """One batched step with same-step autoreset (what SAME_STEP and the SB3 adapter build on).

    ``obs``/``info`` are after the finished sub-envs restarted (their first observation and
    reset info); ``final_obs``/``final_info`` are every sub-env's before the restart (meaningful
    where ``terminated | truncated``).
    """

    obs: Any
    reward: FloatArray
    terminated: NDArray[np.bool_]
    truncated: NDArray[np.bool_]
    info: dict[str, np.ndarray]
    final_obs: Any
    final_info: dict[str, np.ndarray]


class CFRBaseVectorEnv(PublishedFacts, VectorEnv):
    """N robots on one batched simulator, with its own time limit and Gymnasium's three autoreset modes.

    ``autoreset_mode`` (``gymnasium.vector.AutoresetMode``, published in ``metadata["autoreset_mode"]``
    and as ``env.autoreset_mode``), as ``gymnasium.vector.SyncVectorEnv`` defines them:

    * ``NEXT_STEP`` (default): the step after an episode ends resets that sub-env, ignores its
      action and returns its first observation and reset info with reward 0.
    * ``SAME_STEP``: the step that ends an episode resets the sub-env at once and returns its first
      observation and reset info; the last observation and info of the ended episode are in
      ``info["final_obs"]`` (an object array, None where no episode ended) and ``info["final_info"]``
      (arrays, zero where no episode ended), masked by ``info["_final_obs"]``, ``info["_final_info"]``.
    * ``DISABLED``: nothing resets by itself; reset the ended sub-envs with
      ``reset(options={"reset_mask": mask})`` before stepping them again (else ``ResetNeeded``).

    ``reset(options={"reset_mask": mask})`` resets only the sub-envs where ``mask`` is True in any
    mode; the others keep their observation and report nothing (zero rows, ``False`` masks).
    Sub-env ``i`` seeded with ``seed + i`` equals a single env reset with that seed, observations,
    rewards, episode ends and infos alike.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["rgb_array"],
        "render_fps": 20,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        batch: RobotBatch,
        task: Task,
        max_episode_steps: int | None,
        render_mode: str | None,
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode of a vector env must be None or 'rgb_array', got {render_mode!r}")
        if max_episode_steps is not None and (not isinstance(max_episode_steps, int) or max_episode_steps < 1):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}")
        self.num_envs = num_envs
        self._batch = batch
        self._task = task
        self.render_mode = render_mode
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
        self.metadata = {**self.metadata, "render_fps": batch.control_hz, "autoreset_mode": self.autoreset_mode}
        self.max_episode_steps = max_episode_steps
        self.single_observation_space = task.observation_space()
        self.single_action_space = spaces.Box(-1.0, 1.0, (batch.scaling.action_dim,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._rngs = [seeding.np_random(None)[0] for _ in range(num_envs)]
        self._stepper = Stepper(batch, task)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._needs_reset = True
        self._renderer: Any = None
        self._views: list[tuple[float, float] | None] = [None] * num_envs
        self._trails: list[deque[tuple[float, float]]] = [deque(maxlen=TRAIL_LENGTH) for _ in range(num_envs)]

    @property
    def robot_params(self) -> RobotParams:
        """The nominal robot parameters."""
        return self._batch.robot

    # --------------------------------------------------------------- the API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        opts = dict(check_options(options, (*RESET_OPTIONS, "reset_mask")))
        mask = None if "reset_mask" not in opts else check_reset_mask(opts.pop("reset_mask"), self.num_envs)
        seeds = _seeds(seed, self.num_envs)
        if self._needs_reset and mask is not None and not mask.all():
            raise ValueError("the first reset must reset every sub-env (no options['reset_mask'], or all True)")
        indices = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
        self.reset_envs(indices, seeds, [opts] * self.num_envs)
        return self._stepper.observations(), batch_info(self._stepper.info(), mask)

    def reset_envs(
        self, indices: NDArray[np.intp], seeds: list[int | None], options: list[dict[str, Any]]
    ) -> dict[str, np.ndarray]:
        """Start new episodes in sub-envs ``indices``, each with its own seed and reset options.

        ``seeds[i]`` and ``options[i]`` (indexed by sub-env, all ``num_envs`` of them) apply to
        sub-env ``i``; a None seed continues its generator. Returns every sub-env's info arrays.
        Used by :meth:`reset` and by the SB3 adapter (whose ``set_options`` is per sub-env).
        """
        checked = [check_options(o) for o in options]
        for i in indices:
            if seeds[i] is not None or self._needs_reset:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
        self._start_episodes(np.asarray(indices, dtype=np.intp), checked)
        self._needs_reset = False
        return self._stepper.info()

    def step(self, actions: Any) -> tuple[Any, FloatArray, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        if self._needs_reset:
            raise error.ResetNeeded("call reset() before step()")
        mode = self.autoreset_mode
        if mode == AutoresetMode.SAME_STEP:
            result = self.step_same_step(actions)
            info: dict[str, Any] = batch_info(result.info)
            ended = result.terminated | result.truncated
            if ended.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(ended):
                    final_obs[i] = _row(result.final_obs, int(i))
                info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
                info["final_info"], info["_final_info"] = batch_info(result.final_info, ended), ended.copy()
            return result.obs, result.reward, result.terminated, result.truncated, info
        if mode == AutoresetMode.DISABLED and self._autoreset.any():
            ended_envs = np.flatnonzero(self._autoreset).tolist()
            raise error.ResetNeeded(
                f"sub-envs {ended_envs} have ended and autoreset_mode is DISABLED: "
                "reset them with reset(options={'reset_mask': mask}) before stepping again"
            )
        restart = self._autoreset.copy()
        terminated, truncated = self.advance(actions)
        reward = self._task.reward.copy()
        if mode == AutoresetMode.NEXT_STEP and restart.any():
            indices = np.flatnonzero(restart)
            self.restart(indices)
            terminated[indices] = False
            truncated[indices] = False
            reward[indices] = 0.0
        self._autoreset = terminated | truncated
        info = batch_info(self._stepper.info())
        return self._stepper.observations(), reward, terminated, truncated, info

    def step_same_step(self, actions: Any) -> StepResult:
        """Step every sub-env and restart at once those whose episode ended (SAME_STEP; the SB3 adapter's step)."""
        if self._needs_reset:
            raise error.ResetNeeded("call reset() before step()")
        terminated, truncated = self.advance(actions)
        reward = self._task.reward.copy()
        obs = self._stepper.observations()
        info = self._stepper.info()
        ended = terminated | truncated
        final_obs, final_info = obs, info
        if ended.any():
            self.restart(np.flatnonzero(ended))
            obs = self._stepper.observations()
            info = self._stepper.info()
        self._autoreset[:] = False
        return StepResult(obs, reward, terminated, truncated, info, final_obs, final_info)

    def advance(self, actions: Any) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """Step every sub-env (:meth:`Stepper.step`) and apply the time limit; returns ``(terminated, truncated)``."""
        ends = self._stepper.step(actions)
        terminated, truncated = ends.terminated, ends.truncated
        if self.max_episode_steps is not None:
            truncated = truncated | (self._stepper.elapsed >= self.max_episode_steps)
        self._record_trails()
        return terminated, truncated

    def restart(self, indices: NDArray[np.intp]) -> None:
        """Start new episodes in sub-envs ``indices`` (their own generators, no options), as autoreset does."""
        self._start_episodes(indices, [{}] * self.num_envs)

    def _start_episodes(self, indices: NDArray[np.intp], options: list[dict[str, Any]]) -> None:
        self._stepper.start(indices, self._rngs, options)
        self._autoreset[indices] = False
        for i in indices:
            self._views[i] = None
            self._trails[i].clear()
        self._record_trails(indices)

    def current_observations(self) -> Any:
        """The observations of the last step or reset, ``(N, ...)``."""
        return self._stepper.observations()

    # ------------------------------------------------------------- rendering
    def _record_trails(self, indices: Any = None) -> None:
        if self.render_mode is None:
            return
        for i in range(self.num_envs) if indices is None else indices:
            self._trails[i].append(self._stepper.true_position(int(i)))

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One ``(H, W, 3)`` uint8 picture per sub-env, drawn as the single env draws it (Gymnasium's vector layout).

        Vector ``RecordVideo`` tiles them (or keeps the first with ``record_first_only``-style
        options); every sub-env is drawn, so large batches render slowly.
        """
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if self._needs_reset:
            raise error.ResetNeeded("call reset() before render()")
        from cfr_gym.envs.rendering import Renderer

        if self._renderer is None:
            self._renderer = Renderer("rgb_array", render_fps=self._batch.control_hz)
        frames = []
        for i in range(self.num_envs):
            scene, self._views[i] = robot_scene(self._batch, self._task, i, self._trails[i], self._views[i])
            frames.append(self._renderer.render(scene))
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        # Gymnasium closes a vector env from __del__, also one whose __init__ raised before the renderer slot existed
        renderer = getattr(self, "_renderer", None)
        if renderer is not None:
            renderer.close()
            self._renderer = None


def robot_scene(
    batch: RobotBatch, task: Task, index: int, trail: deque[tuple[float, float]], view: tuple[float, float] | None
) -> tuple[Any, tuple[float, float]]:
    """The picture of robot ``index`` (a ``RenderScene``) and the view centre it used, as the single env draws it."""
    from cfr_gym.envs.rendering import RenderScene, follow_view

    sim = batch.sim
    pose = (float(sim.true_pose[index, 0]), float(sim.true_pose[index, 1]), float(sim.true_pose[index, 2]))
    extras = task.render_extras(index)
    half = extras.pop("view_half_width", 3.5)
    home = extras.pop("view_center", (0.0, 0.0))
    view = follow_view(pose[:2], home if view is None else view, half)
    deflection = sim.deflection[index]
    odometry = sim.odometry_pose[index]
    scene = RenderScene(
        pose=pose,
        deflection=(float(deflection[0]), float(deflection[1])),
        frame=batch.robots[index].frame,
        odometry_pose=(float(odometry[0]), float(odometry[1]), float(odometry[2])),
        trail_xy=np.array(trail),
        text=(
            f"t = {sim.time[index]:.2f} s",
            f"u = {sim.measured_speed[index]:.3f} m/s",
            f"c = {sim.measured_curvature[index]:.2f} 1/m",
        ),
        view_center=view,
        view_half_width=half,
        **extras,
    )
    return scene, view


def _row(obs: Any, i: int) -> Any:
    if isinstance(obs, dict):
        return {k: v[i] for k, v in obs.items()}
    return obs[i]
