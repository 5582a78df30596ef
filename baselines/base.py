"""What every reference policy shares: SB3's ``predict()``, the env's published facts, state per env.

A policy sees what any agent sees: the observation, the reset ``info`` and what the env
publishes (``action_scaling``, ``robot_params``, ``step_seconds``, and for path following the
episode's path, ``current_path(i)``). It never reads simulator internals.

``predict(observation, state=None, episode_start=None, deterministic=True) -> (action, state)``
takes one observation ``(D,)`` or a batch ``(N, D)`` (an SB3 ``VecEnv``), so SB3's
``evaluate_policy`` runs these policies as it runs a trained model. Internal state (the dynamic
extension's integrators, a path parameter) lives per env and restarts where ``episode_start`` is
True, on :meth:`BasePolicy.reset`, or on the first call.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.envs.observations import ObservationLayout
from cfr_gym.envs.robot_batch import ActionScaling
from cfr_gym.model.kinematics import deflection_from_curvature
from cfr_gym.model.parameters import RobotParams

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class EnvFacts:
    """What an env publishes for policies.

    Attributes:
        scaling: how actions map to (u, c) or wheel speeds.
        robot: the nominal robot parameters.
        step_seconds: [s] duration of one env step.
        layout: the observation's named entries (read ``obs[:, layout.index("x")]``, no magic numbers).
        path: the env's fixed path (path following with a non-random path), else None.
        chord_feedforward: whether the set-points carry the chord feedforward (then O moves
            sideways while the frame bends; see :func:`unicycle_point`).
        current_path: ``current_path(i)``, the path of env ``i``'s current episode (path following), else None.
    """

    scaling: ActionScaling
    robot: RobotParams
    step_seconds: float
    layout: ObservationLayout
    path: Any = None
    chord_feedforward: bool = True
    current_path: Callable[[int], Any] | None = None


def env_facts(env: Any) -> EnvFacts:
    """The published facts of a Gymnasium env, a cfr-gym vector env or an SB3 ``VecEnv`` over one."""
    if hasattr(env, "get_attr"):  # an SB3 VecEnv (or a Gymnasium SyncVectorEnv): every sub-env alike
        get = lambda name: env.get_attr(name)[0]  # noqa: E731
    else:
        inner = env.unwrapped
        get = lambda name: getattr(inner, name)  # noqa: E731
    try:
        scaling, robot, step = get("action_scaling"), get("robot_params"), get("step_seconds")
        layout = get("observation_layout")
    except AttributeError as exc:
        raise ValueError(f"{type(env).__name__} is not a cfr-gym env (it publishes no action_scaling)") from exc
    try:
        path = get("path")
    except AttributeError:
        path = None
    try:
        chord_feedforward = bool(get("chord_feedforward"))
    except AttributeError:
        chord_feedforward = True
    return EnvFacts(
        scaling,
        robot,
        float(step),
        layout,
        path,
        chord_feedforward=chord_feedforward,
        current_path=_current_path_of(env),
    )


def _current_path_of(env: Any) -> Callable[[int], Any] | None:
    """The env's published ``current_path(i)``: one method over a batch, or one per sub-env (``get_attr``)."""
    inner = getattr(env, "unwrapped", env)
    if callable(getattr(inner, "current_path", None)):  # a cfr-gym env or native vector env
        return inner.current_path
    if hasattr(env, "get_attr"):
        try:
            methods = env.get_attr("current_path")
        except AttributeError:
            return None
        if len({id(getattr(m, "__self__", m)) for m in methods}) == 1:  # the SB3 adapter: one batch
            return methods[0]
        return lambda index: methods[index]()  # a SyncVectorEnv: sub-env i's own method
    return None


def sin_over(x: FloatArray) -> FloatArray:
    """sin(x)/x, 1 at 0 (guards the laws' ``sin(alpha)/alpha`` as alpha -> 0)."""
    return np.sinc(np.asarray(x, dtype=np.float64) / math.pi)


def unicycle_point_offset(c: FloatArray, length: float) -> FloatArray:
    """Offset ``h`` [m] to the left of O of the frame's unicycle point Q under the chord feedforward.

    With the chord feedforward both axle midpoints roll along their headings while the frame bends,
    so O moves sideways at ``(d'/2) tan psi = (l/2) psi' g(psi) tan psi`` with
    ``g(psi) = (psi cos psi - sin psi) / psi^2`` (the chord rate of pure bending, (18)). The point
    ``Q = O + h(psi) n``, ``h(psi) = -(l/2) int_0^psi g(s) tan(s) ds`` (about ``l psi^3 / 18``,
    6 mm at ``psi = 0.6`` rad), moves along the chord: the unicycle the thesis laws assume.
    ``psi`` from the curvature ``c`` [1/m] by (18).
    """
    psi = deflection_from_curvature(np.asarray(c, dtype=np.float64), length)
    # Simpson's rule on 16 panels (the integrand ~ s^2/3 is smooth; error below 1e-10 m)
    nodes = np.linspace(0.0, 1.0, 17)
    weights = np.ones(17)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    s = psi[..., None] * nodes
    safe = np.where(np.abs(s) < 1e-4, 1.0, s)
    g = np.where(np.abs(s) < 1e-4, -s / 3.0, (safe * np.cos(safe) - np.sin(safe)) / safe**2)
    integral = psi * (weights * g * np.tan(s)).sum(axis=-1) / 48.0
    return -0.5 * length * integral


def unicycle_point(
    x: FloatArray, y: FloatArray, phi: FloatArray, c: FloatArray, length: float
) -> tuple[FloatArray, FloatArray]:
    """Position ``(x, y)`` [m] of Q (:func:`unicycle_point_offset`) from O's pose and the curvature [1/m]."""
    h = unicycle_point_offset(c, length)
    return x - h * np.sin(phi), y + h * np.cos(phi)


STEER_POINTS = ("O", "Q")
"""Which point of the frame a thesis law steers as its unicycle: O, as the thesis writes the laws,
or the unicycle point Q of :func:`unicycle_point`, which moves along the chord under the chord
feedforward."""


def resolve_steer_point(steer_point: str | None, chord_feedforward: bool) -> str:
    """The point a thesis law steers: ``steer_point`` if given, else Q under the chord feedforward, else O.

    Without the chord feedforward O itself moves along the chord (Q is O), so the default steers O
    there; with it, the laws as written (steering O) do not complete the thesis paths on the
    default robot (docs/baselines.md), so the default steers Q.
    """
    if steer_point is None:
        return "Q" if chord_feedforward else "O"
    if steer_point not in STEER_POINTS:
        raise ValueError(f"steer_point must be one of {STEER_POINTS} or None, got {steer_point!r}")
    return steer_point


class SteeredPoint:
    """The point a thesis law steers, and the commands for O that make that point the law's unicycle.

    With ``point == "Q"`` (and the chord feedforward on), :meth:`position` moves the observed O
    to Q, and :meth:`commands_for_o` turns the law's ``(u_Q, c_Q)`` into the commands O needs: Q
    sits ``h`` to the left of O, so when O moves at ``u`` on curvature ``c`` Q moves at
    ``u (1 - h c)`` on curvature ``c / (1 - h c)``; inverted, ``c = c_Q / (1 + h c_Q)`` and
    ``u = u_Q / (1 - h c)`` (``h c`` is at most 1.8 % at ``c_max``; ``h'`` while bending is left out).
    """

    def __init__(self, point: str, chord_feedforward: bool, length: float) -> None:
        self.point = point
        self.active = point == "Q" and chord_feedforward
        self.length = float(length)
        self._offset = np.zeros(0)

    def position(self, x: FloatArray, y: FloatArray, phi: FloatArray, c: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(x, y)`` [m] of the steered point from O's pose and the measured curvature ``c`` [1/m]."""
        if not self.active:
            self._offset = np.zeros_like(np.asarray(x, dtype=np.float64))
            return x, y
        self._offset = unicycle_point_offset(c, self.length)
        return x - self._offset * np.sin(phi), y + self._offset * np.cos(phi)

    def commands_for_o(self, u: FloatArray, c: FloatArray) -> tuple[FloatArray, FloatArray]:
        """O's ``(u [m/s], c [1/m])`` that move the point of the last :meth:`position` at the law's ``(u, c)``."""
        if not self.active:
            return u, c
        h = self._offset
        c_o = c / (1.0 + h * c)
        return u / (1.0 - h * c_o), c_o


def positive(name: str, value: float) -> float:
    """``value`` as a float; a non-positive or non-finite gain raises ``ValueError`` naming it."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return float(value)


def non_negative(name: str, value: float) -> float:
    """``value`` as a float; a negative or non-finite one raises ``ValueError`` naming it."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return float(value)


def fraction(name: str, value: float) -> float:
    """``value`` as a float in (0, 1]; anything else raises ``ValueError`` naming it."""
    value = positive(name, value)
    if value > 1.0:
        raise ValueError(f"{name} must lie in (0, 1], got {value!r}")
    return value


class DynamicExtension:
    """The dynamic extension (42)-(43): continuous commands from any initial speed and curvature.

    .. math:: u_a' = u_d' + k_u (u_d - u_a), \\qquad c_a' = c_d' + k_c (c_d - c_a)

    so the errors ``u_d - u_a`` and ``c_d - c_a`` decay as ``exp(-k t)``; integrated exactly over
    each step, from the robot's measured ``(u, c)`` at the start of an episode.
    """

    def __init__(self, k_u: float, k_c: float) -> None:
        self.k_u = positive("k_u", k_u)
        self.k_c = positive("k_c", k_c)
        self.u = np.zeros(0)
        self.c = np.zeros(0)
        self._error_u = np.zeros(0)
        self._error_c = np.zeros(0)

    def allocate(self, n: int) -> None:
        self.u, self.c = np.zeros(n), np.zeros(n)
        self._error_u, self._error_c = np.zeros(n), np.zeros(n)

    def start(
        self, mask: NDArray[np.bool_], u_d: FloatArray, c_d: FloatArray, u_meas: FloatArray, c_meas: FloatArray
    ) -> None:
        """Begin at the measured (u, c) where ``mask``: the commands match the robot at t = 0."""
        self._error_u[mask] = (u_d - u_meas)[mask]
        self._error_c[mask] = (c_d - c_meas)[mask]

    def step(
        self, u_d: FloatArray, c_d: FloatArray, dt: float, fresh: NDArray[np.bool_]
    ) -> tuple[FloatArray, FloatArray]:
        """The commands ``(u_a, c_a)`` for desired ``(u_d, c_d)``; errors decay except where ``fresh``."""
        decay_u, decay_c = math.exp(-self.k_u * dt), math.exp(-self.k_c * dt)
        self._error_u = np.where(fresh, self._error_u, self._error_u * decay_u)
        self._error_c = np.where(fresh, self._error_c, self._error_c * decay_c)
        self.u = u_d - self._error_u
        self.c = c_d - self._error_c
        return self.u, self.c

    def hold(self, mask: NDArray[np.bool_], u: FloatArray, c: FloatArray) -> None:
        """Force the commands to ``(u, c)`` where ``mask`` (e.g. a stop), consistent with ``u_d = u``."""
        self._error_u[mask] = 0.0
        self._error_c[mask] = 0.0
        self.u = np.where(mask, u, self.u)
        self.c = np.where(mask, c, self.c)


class BasePolicy:
    """Base of the reference policies: batch handling, episode starts, action scaling.

    Subclasses implement :meth:`_start` (begin episodes where a mask is True) and :meth:`_act`
    (observations ``(N, D)`` -> commanded ``(u, c)`` [m/s, 1/m], each ``(N,)``).
    """

    #: "motion" policies output (u, c); they need an env in action_mode="motion"
    needs_motion_actions = True

    def __init__(self, env: Any) -> None:
        self.facts = env_facts(env)
        if self.needs_motion_actions and self.facts.scaling.mode != "motion":
            raise ValueError(f"{type(self).__name__} commands (u, c): make the env with action_mode='motion'")
        self.num_envs = 0
        self._started = np.zeros(0, dtype=bool)
        self._reset_infos: dict[int, dict[str, Any]] = {}
        #: how many commands had their curvature saturated at c_max (the env refuses more)
        self.saturated_steps = 0

    def read(self, obs: FloatArray, name: str) -> FloatArray:
        """Observation entry ``name`` of every row of ``obs`` (a block of entries as ``(N, size)``)."""
        piece = self.facts.layout.slice(name)
        return obs[:, piece.start] if piece.stop == piece.start + 1 else obs[:, piece]

    def heading(self, obs: FloatArray, sin_name: str, cos_name: str) -> FloatArray:
        """The angle [rad] an observation gives as its sine and cosine entries."""
        return np.arctan2(self.read(obs, sin_name), self.read(obs, cos_name))

    def goal_frame_pose(self, obs: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """A parking observation's pose of O in the goal frame: ``(x [m], y [m], phi [rad])`` of every row."""
        return self.read(obs, "x"), self.read(obs, "y"), self.heading(obs, "sin_heading", "cos_heading")

    @property
    def dt(self) -> float:
        """[s] one env step."""
        return self.facts.step_seconds

    def speed_limit(self, u_max: float) -> float:
        """``u_max`` [m/s] validated: positive and within the env's own u_max."""
        value = positive("u_max", u_max)
        if value > self.facts.scaling.u_max + 1e-12:
            raise ValueError(f"u_max must not exceed the env's u_max = {self.facts.scaling.u_max:g} m/s, got {u_max!r}")
        return value

    @property
    def c_max(self) -> float:
        """[1/m] the curvature bound of the robot."""
        return self.facts.scaling.c_max

    def reset(self, info: dict[str, Any] | None = None, index: int | None = None) -> None:
        """Restart the episode of env ``index`` (default: every env), with its reset ``info`` if known."""
        if index is None:
            self._started[:] = False
            if info is not None:
                self._reset_infos = {0: info}
        else:
            if index < self._started.size:
                self._started[index] = False
            if info is not None:
                self._reset_infos[index] = info

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's protocol: actions for one observation or a batch, and the (unused) recurrent state."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None, :] if single else obs
        n = batch.shape[0]
        if n != self.num_envs:
            self.num_envs = n
            self._started = np.zeros(n, dtype=bool)
            self._allocate(n)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.size == n:
                self._started[starts] = False
        fresh = ~self._started
        if fresh.any():
            self._start(batch, fresh)
            self._started[:] = True
            for i in np.flatnonzero(fresh):
                self._reset_infos.pop(int(i), None)
        u, c = self._act(batch, fresh)
        actions = self._to_actions(u, c)
        return (actions[0] if single else actions), state

    def _to_actions(self, u: FloatArray, c: FloatArray) -> NDArray[np.float32]:
        s = self.facts.scaling
        over = np.abs(c) > s.c_max
        self.saturated_steps += int(np.count_nonzero(over))
        a_u = np.clip(u / s.u_max, -1.0, 1.0)
        a_c = np.clip(c / s.c_max, -1.0, 1.0)
        return np.stack([a_u, a_c], axis=-1).astype(np.float32)

    def reset_info(self, index: int) -> dict[str, Any] | None:
        """The reset info given for env ``index`` since its episode began, if any."""
        return self._reset_infos.get(index)

    # ------------------------------------------------------------ subclasses
    def _allocate(self, n: int) -> None:
        """Size the per-env state for ``n`` envs."""

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        """Begin episodes where ``mask`` (observations of their first step)."""

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        raise NotImplementedError


class ZeroPolicy(BasePolicy):
    """Does nothing: zero speed, zero curvature. The sanity floor of every benchmark."""

    needs_motion_actions = False

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        obs = np.asarray(observation)
        shape = (self.facts.scaling.action_dim,) if obs.ndim == 1 else (obs.shape[0], self.facts.scaling.action_dim)
        return np.zeros(shape, dtype=np.float32), state
