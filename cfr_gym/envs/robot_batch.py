"""What both environments share, written once and batch-first.

``RobotBatch`` owns the simulator for N robots (N = 1 for a single env), maps actions in
[-1, 1] to physical commands in one place, validates them, draws the per-episode randomisation
and advances the physics. The tasks (parking, path following) and the two env front-ends
(``gymnasium.Env`` and the native vector env) sit on top of it, so no physics or task logic is
written twice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numba as nb
import numpy as np
from numpy.typing import NDArray

from cfr_gym.envs.config import RandomisationConfig, from_mapping, is_real
from cfr_gym.model.parameters import RobotParams
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import PHYSICS_VERSION, CFRSimulator, SimConfig

__all__ = ["PHYSICS_VERSION", "ActionScaling", "RobotBatch", "SimConfig", "make_action_scaling"]

FloatArray = NDArray[np.float64]

PHYSICS_HZ = 1000
ACTION_MODES = ("motion", "wheels")
CLIP_ADVICE = (
    "; nothing is clipped silently: to clip a Gaussian policy's actions, wrap the env in "
    "gymnasium.wrappers.ClipAction (a vector env: gymnasium.wrappers.vector.ClipAction)"
)
"""Appended to the out-of-range action error: the standard fix."""


def allowed_control_rates() -> tuple[int, ...]:
    """Policy rates [Hz] that divide the 1 kHz physics into whole ticks."""
    return tuple(hz for hz in range(1, PHYSICS_HZ + 1) if PHYSICS_HZ % hz == 0)


@dataclass(frozen=True)
class ActionScaling:
    """How an action in [-1, 1] maps to the robot's commands; published by every env.

    ``mode="motion"``: ``action = (a_u, a_c)`` gives speed ``u = a_u * u_max`` [m/s] and
    equivalent curvature ``c = a_c * c_max`` [1/m]. ``mode="wheels"``: ``action = (a_LF, a_RF,
    a_LR, a_RR)`` gives wheel-speed set-points ``a * wheel_speed_max`` [rad/s].

    Attributes:
        mode: "motion" or "wheels".
        u_max: [m/s] speed at ``a_u = 1`` (thesis: 0.3 m/s).
        c_max: [1/m] curvature at ``a_c = 1`` (the frame's bound, 2 psi_max / (l cos psi_max)).
        wheel_speed_max: [rad/s] wheel set-point at ``a = 1``: the largest a pure-bending command
            within (u_max, c_max) asks of any wheel, so both modes reach the same motions.
    """

    mode: str
    u_max: float
    c_max: float
    wheel_speed_max: float

    @property
    def action_dim(self) -> int:
        """2 in motion mode, 4 in wheel mode."""
        return 2 if self.mode == "motion" else 4

    def to_action(self, u: float | FloatArray, c: float | FloatArray) -> FloatArray:
        """The motion-mode action for ``u`` [m/s] and ``c`` [1/m] (for policies that think in (u, c))."""
        if self.mode != "motion":
            raise ValueError("to_action(u, c) needs action_mode='motion'")
        return np.stack(
            [np.asarray(u, dtype=np.float64) / self.u_max, np.asarray(c, dtype=np.float64) / self.c_max], -1
        )

    def to_wheel_action(self, wheel_speeds: FloatArray) -> FloatArray:
        """The wheel-mode action for four wheel-speed set-points [rad/s]."""
        return np.asarray(wheel_speeds, dtype=np.float64) / self.wheel_speed_max


def make_action_scaling(robot: RobotParams, mode: str, u_max: float) -> ActionScaling:
    """The scaling for ``robot``: validates ``mode`` and ``u_max``."""
    if mode not in ACTION_MODES:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {mode!r}")
    if not (is_real(u_max) and 0.0 < u_max <= robot.max_speed):
        raise ValueError(f"u_max must lie in (0, {robot.max_speed:.4g}] m/s, got {u_max!r}")
    frame = robot.frame
    psi = frame.psi_max
    wheel_max = (u_max / math.cos(psi) + frame.half_track * u_max * frame.c_max) / frame.wheel_radius
    return ActionScaling(mode, float(u_max), frame.c_max, wheel_max)


@nb.njit(cache=True)
def _first_outside_unit_box(actions: FloatArray) -> tuple[int, int]:
    for i in range(actions.shape[0]):
        for j in range(actions.shape[1]):
            if not (abs(actions[i, j]) <= 1.0):
                return i, j
    return -1, -1


COMMON_READINGS = (
    "true_pose",
    "odometry_pose",
    "deflection",
    "measured_speed",
    "measured_curvature",
    "traction_usage",
    "slip_distance",
    "chord_mismatch_distance",
    "wheel_slip_velocity",
    "wheel_slip_distance",
    "wheel_voltages",
    "time",
)
"""The simulator readings every env reports in its info, under these names."""


class RobotBatch:
    """N robots, their commands and their per-episode randomisation.

    Args:
        num_envs: N.
        robot: robot parameters (default the PCTR with calibrated wheel loops).
        control_hz: policy rate [Hz]; 1 kHz must be a whole multiple of it.
        action_mode: "motion" ((u, c) commands) or "wheels" (four wheel-speed set-points).
        u_max: [m/s] speed at full action.
        randomisation: what to redraw at each reset.
        observe_true_pose: observations from the true pose instead of odometry.
        sim_config: simulator settings, a ``SimConfig`` or a dict of its fields; ``engine="mujoco"``
            runs the robots on the MuJoCo engine (``cfr_gym.sim.mujoco_engine.MujocoSimulator``).
    """

    def __init__(
        self,
        num_envs: int,
        robot: RobotParams | None,
        control_hz: int,
        action_mode: str,
        u_max: float,
        randomisation: RandomisationConfig,
        observe_true_pose: bool = False,
        sim_config: SimConfig | None = None,
    ) -> None:
        if isinstance(control_hz, bool) or not isinstance(control_hz, int) or control_hz not in allowed_control_rates():
            raise ValueError(f"control_hz must be an integer that divides {PHYSICS_HZ} Hz, one of "
                             f"{allowed_control_rates()}, got {control_hz!r}")  # fmt: skip
        self.robot = robot if robot is not None else pctr_robot()
        if not isinstance(self.robot, RobotParams):
            raise ValueError(f"robot must be a RobotParams, got {type(self.robot).__name__}")
        self.control_hz = control_hz
        self.ticks = PHYSICS_HZ // control_hz
        self.step_seconds = self.ticks / PHYSICS_HZ
        self.scaling = make_action_scaling(self.robot, action_mode, u_max)
        self.randomisation = randomisation
        if not isinstance(observe_true_pose, bool):
            raise ValueError(f"observe_true_pose must be a bool, got {observe_true_pose!r}")
        self.observe_true = observe_true_pose
        config = from_mapping(SimConfig, sim_config, "sim_config")
        if config.engine == "mujoco":
            from cfr_gym.sim.mujoco_engine import MujocoSimulator

            self.sim: CFRSimulator = MujocoSimulator(num_envs, self.robot, config)
        else:
            self.sim = CFRSimulator(num_envs, self.robot, config)
        self.num_envs = num_envs
        self.previous_action = np.zeros((num_envs, self.scaling.action_dim))
        self.robots: list[RobotParams] = [self.robot] * num_envs

    @classmethod
    def from_env_arguments(cls, num_envs: int, arguments: dict[str, Any]) -> RobotBatch:
        """The batch of an env's keyword arguments; takes out the ones every env shares, leaves the task's."""
        randomisation = from_mapping(RandomisationConfig, arguments.pop("randomisation"), "randomisation")
        return cls(
            num_envs,
            arguments.pop("robot"),
            arguments.pop("control_hz"),
            arguments.pop("action_mode"),
            arguments.pop("u_max"),
            randomisation,
            arguments.pop("observe_true_pose"),
            arguments.pop("sim_config"),
        )

    def reset_robot(self, index: int, pose: FloatArray, rng: np.random.Generator) -> None:
        """Redraw robot ``index``'s randomised parameters and put it at rest at ``pose`` (x, y, phi)."""
        spec = self.randomisation
        if spec.changes_robot:
            robot = self._draw_robot(rng)
            self.sim.set_robot_params(robot, [index])
            self.robots[index] = robot
        if spec.odometry_noise > 0.0:
            scale = rng.uniform(1.0 - spec.odometry_noise, 1.0 + spec.odometry_noise, 4)
            self.sim.set_odometry_scale(scale[None, :], [index])
        self.sim.reset(np.asarray(pose, dtype=np.float64).reshape(1, 3), [index])
        self.previous_action[index] = 0.0

    def _draw_robot(self, rng: np.random.Generator) -> RobotParams:
        spec, base = self.randomisation, self.robot
        wheels, frame = base.wheels, base.frame
        if spec.plant_mismatch > 0.0:
            m = spec.plant_mismatch
            assert wheels.plant_gains is not None
            gains = tuple(float(g) for g in np.asarray(wheels.plant_gains) * rng.uniform(1 - m, 1 + m, 4))
            poles = tuple(float(p) for p in np.asarray(wheels.plant_poles) * rng.uniform(1 - m, 1 + m, 4))
            wheels = replace(wheels, plant_gains=gains, plant_poles=poles)  # type: ignore[arg-type]
        if spec.encoder_counts is not None:
            assert isinstance(spec.encoder_counts, tuple)  # __post_init__ makes it a (low, high) range
            low, high = spec.encoder_counts
            wheels = replace(wheels, encoder_counts=int(rng.integers(low, high + 1)))
        if spec.friction is not None:
            assert isinstance(spec.friction, tuple)  # __post_init__ makes it a (low, high) range
            frame = replace(frame, friction_coefficient=float(rng.uniform(*spec.friction)))
        return RobotParams(frame=frame, wheels=wheels)

    def validate_actions(self, actions: object) -> FloatArray:
        """Actions as a float64 ``(N, action_dim)`` array; non-finite or outside [-1, 1] raises.

        Integers and floats of any dtype are accepted; bools, strings, complex numbers and masked
        arrays (whose masked entries hold no value) are refused, never converted.
        """
        raw = np.asarray(actions)
        if isinstance(actions, np.ma.MaskedArray) or raw.dtype.kind not in "fiu":
            what = "a masked array" if isinstance(actions, np.ma.MaskedArray) else f"dtype {raw.dtype}"
            raise ValueError(f"action must hold real numbers (integers or floats), got {what}: {actions!r}")
        arr = np.asarray(raw, dtype=np.float64)
        shape = (self.num_envs, self.scaling.action_dim)
        if arr.shape != shape:
            if self.num_envs == 1 and arr.shape == shape[1:]:
                arr = arr.reshape(shape)
            else:
                raise ValueError(
                    f"action must have shape {shape[1:] if self.num_envs == 1 else shape}, got {arr.shape}"
                )
        env, column = _first_outside_unit_box(arr)
        if env >= 0:
            where = f"action[{column}]" if self.num_envs == 1 else f"actions[{env}, {column}]"
            value = float(arr[env, column])
            fix = CLIP_ADVICE if math.isfinite(value) else ""
            raise ValueError(f"{where} must be finite and within [-1, 1], got {value!r}{fix}")
        return arr

    def apply(self, actions: FloatArray) -> None:
        """Send validated actions to the robots and advance one policy step."""
        s = self.scaling
        if s.mode == "motion":
            self.sim.command_motion(actions[:, 0] * s.u_max, actions[:, 1] * s.c_max)
        else:
            self.sim.command_wheels(actions * s.wheel_speed_max)
        self.sim.advance(self.ticks)

    @property
    def state(self) -> FloatArray:
        """Read-only view of the simulator state rows."""
        return self.sim.state_view()

    def common_info(self) -> dict[str, FloatArray]:
        """Per-step facts every env reports, as ``(N, ...)`` arrays: the simulator's :data:`COMMON_READINGS`."""
        sim = self.sim
        return {name: getattr(sim, name) for name in COMMON_READINGS}

    def common_info_row(self, index: int) -> dict[str, Any]:
        """Robot ``index``'s row of :meth:`common_info` (``np.float64`` scalars, fresh arrays), from its row alone."""
        return self.sim.row_readings(index, COMMON_READINGS)
