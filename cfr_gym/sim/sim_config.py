"""The simulator's settings (:class:`SimConfig`) and each robot's parameter row (:func:`pack_params`).

The row holds the robot's constants with its wheel loops discretised exactly: the DSP holds each
motor voltage for one tick and reads the encoders once a tick, so the plant (driven by a held
voltage) and the encoder filter (driven by a held, quantised angle) are discretised with a
zero-order hold (the matrix exponential of ``scipy.signal.cont2discrete``'s ``method="zoh"``,
written out here so that making an environment does not import ``scipy.signal``), not by Euler.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from cfr_gym.model.motor import motor_model
from cfr_gym.model.parameters import RobotParams
from cfr_gym.sim import layout

FloatArray = NDArray[np.float64]


CONTACT_MODELS = ("friction", "rolling")
"""Wheel-ground contact models: physics v2 (friction circle) and v1 (always rolling)."""

ENGINES = ("fast", "mujoco")
"""Physics engines: the compiled kernel (``CFRSimulator``) and the MuJoCo robot (``MujocoSimulator``)."""


@dataclass(frozen=True)
class SimConfig:
    """Settings of the simulator itself (not of the robot).

    Attributes:
        dt: [s] physics tick (thesis: the DSP ran at 1 kHz).
        wheel_dynamics: simulate the four wheel loops (``False``: each wheel turns exactly at its
            set-point and its speed is sensed exactly, i.e. ideal kinematics; it needs
            ``contact="rolling"``, since an ideal wheel's speed jumps would ask unbounded forces).
        encoder_quantisation: quantise wheel angles to encoder counts (``False``: an ideal encoder).
        deflection_rate_limit: [rad/s] fastest change of the deflection ``psi`` that the
            set-point generator commands when the curvature command jumps (assumed 1.5 rad/s:
            bending at that rate alone takes about ``a psi' / r_w`` = 4 rad/s of wheel speed,
            the same as driving at u_max = 0.3 m/s).
        bend_feedback_gain: [1/s] in (u, c) mode, how fast the set-point generator corrects the
            frame's bend towards pure bending at the commanded deflection, from the deflections
            odometry estimates (``0`` is the thesis's open-loop (21): any error the wheel loops
            leave in the bend then persists and the S-shape ``delta_f + delta_r`` drifts).
            Assumed 2.0 1/s, slower than the wheel loops (settling about 0.5 s).
        threads: CPU threads the kernel's loop over robots may use. ``1`` (the default) always
            runs the serial kernel: wherever a learner runs beside the env, numba's threads fight
            the learner's for the cores (measured on 2 cores: SB3 PPO on 64 envs 822-1,342
            env-steps/s with all threads against 9,460-9,993 with one; ``cfr-gym speed`` measures
            both on your machine). ``0``: numba's thread count (all cores); ``k > 1``: ``k``
            threads. Results do not depend on it (each robot's arithmetic is the same).
        parallel_threshold: with ``threads != 1``, batches of at least this many robots run on the
            threaded kernel (smaller ones serially).
        contact: ``"friction"`` (the default, physics v2): each wheel transmits at most mu N,
            combined along and across the wheel, and slides beyond it; ``"rolling"``: the v1
            model, wheels always roll and traction is only reported (kept as an ablation).
        chord_feedforward: in (u, c) mode, give the axles ``(u +- d'/2) / cos psi`` so that they
            follow the chord's change ``d'`` while the frame bends (physics v2; O then moves
            sideways at ``(d'/2) tan psi``). ``False`` is v1's (19), ``u / cos psi`` for both:
            the equivalent unicycle of (16)-(21), whose chord mismatch is lost as slip.
        engine: ``"fast"`` (the default): the compiled kernel, ``CFRSimulator``; ``"mujoco"``: the
            same robot software on an independent MuJoCo model of the robot
            (``cfr_gym.sim.mujoco_engine.MujocoSimulator``, the ``mujoco`` extra), for the
            sim-to-sim gap (docs/benchmark.md).
    """

    dt: float = 1e-3
    wheel_dynamics: bool = True
    encoder_quantisation: bool = True
    deflection_rate_limit: float = 1.5
    bend_feedback_gain: float = 2.0
    threads: int = 1
    parallel_threshold: int = 64
    contact: str = "friction"
    chord_feedforward: bool = True
    engine: str = "fast"

    def __post_init__(self) -> None:
        if not (isinstance(self.dt, float | int) and 0.0 < self.dt <= 0.01):
            raise ValueError(f"SimConfig.dt must lie in (0, 0.01] s, got {self.dt!r}")
        if not (isinstance(self.deflection_rate_limit, float | int) and self.deflection_rate_limit > 0.0):
            raise ValueError(f"SimConfig.deflection_rate_limit must be > 0 rad/s, got {self.deflection_rate_limit!r}")
        if not (isinstance(self.bend_feedback_gain, float | int) and 0.0 <= self.bend_feedback_gain <= 50.0):
            raise ValueError(f"SimConfig.bend_feedback_gain must lie in [0, 50] 1/s, got {self.bend_feedback_gain!r}")
        available = numba_threads()
        if isinstance(self.threads, bool) or not (isinstance(self.threads, int) and 0 <= self.threads <= available):
            raise ValueError(
                f"SimConfig.threads must be an integer in [0, {available}] (0: all of numba's {available}), "
                f"got {self.threads!r}"
            )
        if not (isinstance(self.parallel_threshold, int) and self.parallel_threshold >= 1):
            raise ValueError(f"SimConfig.parallel_threshold must be an integer >= 1, got {self.parallel_threshold!r}")
        if not isinstance(self.chord_feedforward, bool):
            raise ValueError(f"SimConfig.chord_feedforward must be a bool, got {self.chord_feedforward!r}")
        if self.contact not in CONTACT_MODELS:
            raise ValueError(f"SimConfig.contact must be one of {CONTACT_MODELS}, got {self.contact!r}")
        if not self.wheel_dynamics and self.contact == "friction":
            # an ideal wheel changes speed within one tick: the force that takes is unbounded, so
            # against a friction limit every command change would be an impulsive slide
            raise ValueError(
                "SimConfig.wheel_dynamics=False (ideal wheels, which change speed within a tick) needs "
                "contact='rolling': against the friction limit each command change would slide impulsively"
            )
        if self.engine not in ENGINES:
            raise ValueError(f"SimConfig.engine must be one of {ENGINES}, got {self.engine!r}")


def numba_threads() -> int:
    """The most threads numba may use here (``NUMBA_NUM_THREADS``, default the CPU count)."""
    import numba

    # numba.config sets its settings from the environment at import (globals()), unseen by its type information
    return int(numba.config.NUMBA_NUM_THREADS)  # type: ignore[attr-defined]


def plant_zoh(gain: float, pole: float, dt: float) -> tuple[float, float, float, float]:
    r"""Exact ZOH discretisation of ``Theta'' = -p Theta' + b V`` (state ``(Theta, omega)``), closed form.

    Returns ``(angle_from_speed, speed_decay, angle_from_volt, speed_from_volt)``, so that per tick
    ``Theta += angle_from_speed * omega + angle_from_volt * V`` and
    ``omega = speed_decay * omega + speed_from_volt * V``:

    .. math::
        e = e^{-p\,dt}, \quad \omega^+ = e\,\omega + \frac{b (1 - e)}{p} V, \quad
        \Theta^+ = \Theta + \frac{1 - e}{p}\,\omega + \frac{b}{p}\Big(dt - \frac{1 - e}{p}\Big) V

    ``1 - e`` comes from ``expm1`` so that a slow pole keeps its digits. ``gain`` [rad/(V s^2)] (or
    [rad/(N m s^2)] for a torque input), ``pole`` [1/s], ``dt`` [s].
    """
    one_minus_e = -math.expm1(-pole * dt)
    lag = one_minus_e / pole  # [s]
    return lag, 1.0 - one_minus_e, gain * (dt - lag) / pole, gain * lag


def speed_sensor_zoh(omega_f: float, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ZOH discretisation of the encoder filter and derivative ``s omega_f^2 / (s + omega_f)^2``.

    Returns ``(A, B, C)`` (2x2, 2, 2): ``x <- A x + B q`` with the quantised angle ``q``, and the
    sensed speed ``C x`` (the transfer function is strictly proper, so there is no direct term).
    """
    from scipy import linalg  # deferred: only making a simulator needs it

    # controller canonical form of s wf^2 / (s^2 + 2 wf s + wf^2), as scipy.signal.tf2ss builds it
    a = np.array([[-2.0 * omega_f, -omega_f * omega_f], [1.0, 0.0]])
    b = np.array([[1.0], [0.0]])
    c = np.array([omega_f * omega_f, 0.0])
    # ZOH: expm of dt [[A, B], [0, 0]] holds A_d and B_d in its top rows (cont2discrete's zoh)
    em = np.vstack((np.hstack((a, b)), np.zeros((1, 3))))
    ms = linalg.expm(dt * em)[:2, :]
    return ms[:, :2], ms[:, 2], c


@lru_cache(maxsize=256)
def pack_params(robot: RobotParams, config: SimConfig) -> FloatArray:
    """One simulator parameter row for ``robot`` (calibrated wheel loops required)."""
    wheels, frame = robot.wheels, robot.frame
    if not wheels.is_calibrated:
        raise ValueError("RobotParams.wheels is not calibrated: use calibrate_wheel_loops() or pctr_robot()")
    assert wheels.plant_gains is not None
    row = np.zeros(layout.PARAM_SIZE)
    row[layout.LENGTH] = frame.length
    row[layout.HALF_TRACK] = frame.half_track
    row[layout.WHEEL_RADIUS] = frame.wheel_radius
    row[layout.STIFFNESS] = frame.bending_stiffness
    row[layout.PSI_MAX] = frame.psi_max
    row[layout.DEFLECTION_STOP] = frame.deflection_stop
    row[layout.QUARTER_MASS] = frame.mass / 4.0
    row[layout.TRACTION_LIMIT] = frame.traction_limit_per_wheel
    row[layout.C_MAX] = frame.c_max
    row[layout.MAX_WHEEL_SPEED] = robot.max_wheel_speed
    row[layout.MAX_SPEED] = robot.max_speed
    row[layout.ENCODER_STEP] = wheels.encoder_step
    row[layout.SUPPLY_VOLTAGE] = wheels.supply_voltage
    row[layout.PSI_RATE_LIMIT] = config.deflection_rate_limit
    row[layout.DT] = config.dt
    row[layout.BEND_GAIN] = config.bend_feedback_gain
    fa, fb, fc = speed_sensor_zoh(wheels.filter_cutoff, config.dt)
    motor = motor_model(robot)
    j_w, j_eff = motor.wheel_inertia, motor.effective_inertia
    for w in range(4):
        base = layout.WHEEL_PARAMS + w * layout.WHEEL_PARAM_SIZE
        pole = wheels.plant_poles[w]
        plant = plant_zoh(wheels.plant_gains[w], pole, config.dt)
        row[base + layout.P_ANGLE_FROM_SPEED : base + layout.P_SPEED_FROM_VOLT + 1] = plant
        # the load torque enters the rolling plant J_eff w' = K V - C w + tau as V does, scaled 1/K
        _, _, angle_load, speed_load = plant_zoh(1.0 / j_eff, pole, config.dt)
        row[base + layout.P_ANGLE_FROM_LOAD] = angle_load
        row[base + layout.P_SPEED_FROM_LOAD] = speed_load
        # the wheel alone, J_w w' = K V - C w - r F_x: the same motor, a faster pole C / J_w
        k, c = motor.torque_per_volt[w], motor.damping[w]
        alone = plant_zoh(k / j_w, c / j_w, config.dt)
        row[base + layout.S_ANGLE_FROM_SPEED : base + layout.S_SPEED_FROM_VOLT + 1] = alone
        _, _, angle_torque, speed_torque = plant_zoh(1.0 / j_w, c / j_w, config.dt)
        row[base + layout.S_ANGLE_FROM_TORQUE] = angle_torque
        row[base + layout.S_SPEED_FROM_TORQUE] = speed_torque
        row[base + layout.TORQUE_PER_VOLT] = k
        row[base + layout.DAMPING] = c
        row[base + layout.F_A00 : base + layout.F_A11 + 1] = fa.ravel()
        row[base + layout.F_B0 : base + layout.F_B1 + 1] = fb
        row[base + layout.F_C0 : base + layout.F_C1 + 1] = fc
        k_c = wheels.k_c_si[w]
        row[base + layout.K_PROPORTIONAL] = k_c
        row[base + layout.K_INTEGRAL] = k_c * wheels.pi_zero
        row[base + layout.ODOMETRY_SCALE] = 1.0
    row[layout.CONTACT_FRICTION] = 1.0 if config.contact == "friction" else 0.0
    row[layout.CHORD_FEEDFORWARD] = 1.0 if config.chord_feedforward else 0.0
    row[layout.BRAKE_TORQUE] = wheels.holding_brake_torque
    row.setflags(write=False)
    return row
