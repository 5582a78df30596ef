"""A MuJoCo model of the PCTR: an independent engine to check the fast kernel (``cfr_gym.sim``) against.

The robot as MuJoCo bodies, every number taken from the same ``RobotParams`` the fast model uses:

* **two axle bodies**, the front one free (6 degrees of freedom), each carrying half the mass
  ``m/2`` with a yaw inertia ``(m/2) a^2`` about its midpoint (the fast model lumps the mass at
  the wheels: each contact carries ``m/4``, see ``cfr_gym.model.motor``). The centre of mass of
  each axle sits at ground height, so horizontal ground forces tip nothing and each wheel keeps
  the static load ``m g / 4`` the fast model assumes (a real robot would shift load when it
  accelerates; the fast model does not model that, and the check is of the friction limit, not
  of load transfer);
* **the spring-steel strip** as a chain of ``segments`` rigid links joined by hinges about the
  vertical, each hinge a torsion spring ``EI / h`` (``h = l / segments``). The hinges sit at the
  middles of ``segments`` equal parts of the strip, so the end links (``h/2``) are clamped square
  to the axles, and a uniform moment ``M`` turns the strip by ``M l / EI`` in all, as the
  Euler-Bernoulli beam does (Hencky's bar chain: the end loads and the chord converge as ``h^2``);
* **four wheels** on hinges along their axle, each a sphere of radius ``r_w`` touching the floor at
  one point (a point contact, as the fast model's wheels), elliptic friction cone (a friction
  circle), coefficient ``mu``, no torsional or rolling friction;
* **four motors**: a torque ``K V - C omega`` on each wheel hinge (``K`` stall torque per volt,
  ``C`` back-EMF plus viscous damping) with the wheel's reflected rotor inertia ``J_w`` as the
  hinge's armature. Rolling with its ``m/4`` this is ``J_eff omega' = K V - C omega``,
  ``J_eff = J_w + (m/4) r_w^2``: the calibrated plant ``b / (s (s + p))`` (``cfr_gym.model.motor``).
  Unlike the fast model's rolling wheels, these motors carry whatever ground force the beam and
  the inertia ask (``J_w omega' = K V - C omega - r_w F_x``), rolling or sliding;
* **the robot's software at 1 kHz**, as on the DSP: encoder counts, the filter and derivative, the
  PI with saturation and back-calculation anti-windup (the fast model's own gains and discretisation,
  ``cfr_gym.sim.discretise``), and in ``(u, c)`` mode the set-point generator (16)-(21) with the
  bend feedback from odometry deflections. MuJoCo integrates the physics under the held
  voltages in several substeps per tick.

What the engine is *not* asked to reproduce: the mechanical deflection stop (0.9 rad; the runner
raises if a deflection passes it, since the chain has no equivalent).

Readings mirror ``CFRSimulator``: ``true_pose`` (the chord midpoint O and the chord heading),
``deflection`` (each axle's heading relative to the chord), ``wheel_speeds``, ``wheel_voltages``,
plus what only an engine with real contacts can report: per-wheel contact forces, slip velocity of
each contact (the wheel's material point at the contact relative to the floor) and slip distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from cfr_gym.model.parameters import STANDARD_GRAVITY, WHEEL_NAMES, RobotParams
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim.discretise import SimConfig, speed_sensor_zoh

FloatArray = NDArray[np.float64]

_WHEEL_SIDE = (1.0, -1.0, 1.0, -1.0)  # LF, RF, LR, RR: left is +y in the axle frame
_WHEEL_MASS = 0.01  # [kg] of each wheel's own body (part of m/2 per axle, not extra)


@dataclass(frozen=True)
class EngineSettings:
    """How the robot is put into MuJoCo (not robot parameters: those come from ``RobotParams``).

    Attributes:
        segments: hinges in the strip; the Hencky chain's error in the end loads and the chord
            falls as ``1/segments^2`` (from 10 to 20 segments the pose after 6 s moves by under
            7 mm and 0.004 rad, see ``tools/engine_agreement.py --convergence``).
        substeps: MuJoCo steps per 1 kHz control tick (the voltage is held over them).
        contact_time_constant: [s] MuJoCo's ``solref`` time constant of the floor contacts: how
            soft the normal and friction constraints are (at least two MuJoCo steps).
        impratio: ratio of friction to normal constraint impedance; large makes sticking
            contacts stiff against creep.
        noslip_iterations: MuJoCo's post-solve that removes the creep of sticking contacts.
        hinge_armature: [kg m^2] added rotational inertia of each strip hinge, which keeps the
            massless-strip chain's local modes slow enough for the step (the strip itself is
            massless in the fast model).
    """

    segments: int = 10
    substeps: int = 2
    contact_time_constant: float = 0.002
    impratio: float = 10.0
    noslip_iterations: int = 20
    hinge_armature: float = 1e-4

    def __post_init__(self) -> None:
        if not (isinstance(self.segments, int) and self.segments >= 2):
            raise ValueError(f"EngineSettings.segments must be an integer >= 2, got {self.segments!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"EngineSettings.substeps must be an integer >= 1, got {self.substeps!r}")
        for name in ("contact_time_constant", "impratio", "hinge_armature"):
            value = getattr(self, name)
            if not (isinstance(value, float | int) and value > 0.0):
                raise ValueError(f"EngineSettings.{name} must be > 0, got {value!r}")
        if not (isinstance(self.noslip_iterations, int) and self.noslip_iterations >= 0):
            raise ValueError(
                f"EngineSettings.noslip_iterations must be an integer >= 0, got {self.noslip_iterations!r}"
            )


@dataclass(frozen=True)
class MotorConstants:
    """Per-wheel motor constants: ``K`` [N m/V], ``C`` [N m s/rad], and ``J_w`` [kg m^2]."""

    torque_per_volt: tuple[float, ...]
    damping: tuple[float, ...]
    wheel_inertia: float


def motor_constants(robot: RobotParams) -> MotorConstants:
    """The motor model of the fast simulator (``cfr_gym.model.motor``): ``K = b J_eff``, ``C = p J_eff``."""
    from cfr_gym.model.motor import motor_model

    motor = motor_model(robot)
    return MotorConstants(motor.torque_per_volt, motor.damping, motor.wheel_inertia)


def build_mjcf(robot: RobotParams, mu: float, settings: EngineSettings, dt: float) -> str:
    """The MJCF text of ``robot`` on a flat floor with friction ``mu``, control tick ``dt`` [s]."""
    frame = robot.frame
    length, a, r = frame.length, frame.half_track, frame.wheel_radius
    axle_mass = frame.mass / 2.0
    motor = motor_constants(robot)
    n = settings.segments
    h = length / n
    hinge_stiffness = frame.bending_stiffness / h  # a uniform moment M turns each hinge by M h / EI
    seg_mass = 1e-4  # [kg] the strip is massless in the fast model; MuJoCo needs a little
    seg_inertia = 1e-8
    wheel_own = 0.5 * _WHEEL_MASS * r * r  # spin inertia of the wheel body; the rest is armature
    # yaw inertia of an axle (m/2) a^2 in all: the wheel bodies contribute m_w a^2 each
    axle_yaw = axle_mass * a * a - 2.0 * _WHEEL_MASS * a * a
    body_mass = axle_mass - 2.0 * _WHEEL_MASS
    armature = motor.wheel_inertia - wheel_own

    def axle(name: str, first: int) -> str:
        wheels = []
        for k in (first, first + 1):
            y = _WHEEL_SIDE[k] * a
            wheels.append(
                f'<body name="{WHEEL_NAMES[k]}" pos="0 {y:.17g} 0">'
                f'<joint name="{WHEEL_NAMES[k]}" type="hinge" axis="0 1 0" armature="{armature:.17g}"/>'
                f'<inertial pos="0 0 0" mass="{_WHEEL_MASS}" '
                f'diaginertia="{0.25 * _WHEEL_MASS * r * r:.17g} {wheel_own:.17g} {0.25 * _WHEEL_MASS * r * r:.17g}"/>'
                f'<geom name="{WHEEL_NAMES[k]}" type="sphere" size="{r:.17g}" contype="2" conaffinity="0" '
                f'condim="3" friction="{mu:.17g} 0 0"/>'
                "</body>"
            )
        # centre of mass at ground height (z = -r below the wheel axis): no load transfer
        return (
            f'<inertial pos="0 0 {-r:.17g}" mass="{body_mass:.17g}" '
            f'diaginertia="{axle_yaw:.17g} {axle_yaw:.17g} {axle_yaw:.17g}"/>'
            f'<geom type="box" size="0.02 {a:.17g} 0.01" contype="0" conaffinity="0" mass="0"/>' + "".join(wheels)
        )

    # the strip: hinge i at (i - 1/2) h behind the front axle, links of h between them
    strip_open = []
    for i in range(n):
        offset = h / 2.0 if i == 0 else h
        strip_open.append(
            f'<body name="strip{i}" pos="{-offset:.17g} 0 0">'
            f'<joint name="bend{i}" type="hinge" axis="0 0 1" stiffness="{hinge_stiffness:.17g}" '
            f'armature="{settings.hinge_armature:.17g}"/>'
            f'<inertial pos="{-h / 2:.17g} 0 0" mass="{seg_mass}" '
            f'diaginertia="{seg_inertia} {seg_inertia} {seg_inertia}"/>'
        )
    strip_close = "</body>" * n
    rear = f'<body name="rear_axle" pos="{-h / 2.0:.17g} 0 0">{axle("rear", 2)}</body>'

    actuators = "".join(
        f'<general name="motor_{WHEEL_NAMES[k]}" joint="{WHEEL_NAMES[k]}" gainprm="{motor.torque_per_volt[k]:.17g}" '
        f'biastype="affine" biasprm="0 0 {-motor.damping[k]:.17g}" ctrllimited="true" '
        f'ctrlrange="{-robot.wheels.supply_voltage:.17g} {robot.wheels.supply_voltage:.17g}"/>'
        for k in range(4)
    )
    timestep = dt / settings.substeps
    return f"""
<mujoco model="pctr">
  <option timestep="{timestep:.17g}" gravity="0 0 {-STANDARD_GRAVITY:.17g}" integrator="implicitfast"
          cone="elliptic" impratio="{settings.impratio:.17g}" noslip_iterations="{settings.noslip_iterations}"/>
  <default><geom solref="{settings.contact_time_constant:.17g} 1"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="2" condim="3" friction="{mu:.17g} 0 0"/>
    <body name="front_axle" pos="0 0 {r:.17g}">
      <freejoint name="root"/>
      {axle("front", 0)}
      {"".join(strip_open)}{rear}{strip_close}
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>
"""


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _chord(delta_f: float, delta_r: float, length: float) -> float:
    """Chord of the bent strip as the robot's odometry models it (``cfr_gym.model.kinematics.chord_length``)."""
    psi_m = 0.5 * (delta_f - delta_r)
    beta = 0.5 * (delta_f + delta_r)
    sinc = math.sin(psi_m) / psi_m if psi_m != 0.0 else 1.0
    return length * sinc / (1.0 + beta * beta / 10.0)


def _deadband(x: float, width: float) -> float:
    """``x`` moved towards 0 by ``width``, and 0 within ``width`` of 0."""
    if x > width:
        return x - width
    if x < -width:
        return x + width
    return 0.0


def _deflection_for_curvature(c: float, length: float) -> float:
    """``psi`` with ``psi / cos psi = c l / 2`` (18), by Newton's method."""
    y = abs(c) * 0.5 * length
    psi = min(y, 0.5 * math.pi)
    for _ in range(60):
        step = (psi - y * math.cos(psi)) / (1.0 + y * math.sin(psi))
        psi -= step
        if abs(step) <= 1e-15 * max(1.0, psi):
            break
    return math.copysign(psi, c)


class MujocoRobot:
    """One PCTR in MuJoCo with the robot's 1 kHz wheel loops; the reading names of ``CFRSimulator``.

    Args:
        robot: calibrated robot parameters (default the PCTR); ``robot.frame.friction_coefficient``
            is the floor's ``mu``.
        settings: how the robot is built in MuJoCo.
        config: the fast model's simulator settings whose robot software this runner shares: the
            control tick ``dt``, ``deflection_rate_limit``, ``bend_feedback_gain`` and
            ``chord_feedforward`` (default ``SimConfig()``).
    """

    def __init__(
        self,
        robot: RobotParams | None = None,
        settings: EngineSettings | None = None,
        config: SimConfig | None = None,
    ) -> None:
        self.robot = robot if robot is not None else pctr_robot()
        self.settings = settings if settings is not None else EngineSettings()
        config = config if config is not None else SimConfig()
        dt = config.dt
        deflection_rate_limit = config.deflection_rate_limit
        bend_feedback_gain = config.bend_feedback_gain
        self._chord_feedforward = config.chord_feedforward
        self.dt = dt
        wheels, frame = self.robot.wheels, self.robot.frame
        if wheels.plant_gains is None or wheels.k_c_scale is None:
            raise ValueError("robot.wheels is not calibrated: use calibrate_wheel_loops() or pctr_robot()")
        self.mu = frame.friction_coefficient
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(self.robot, self.mu, self.settings, dt))
        self.data = mujoco.MjData(self.model)
        self._wheel_qpos = [self.model.jnt_qposadr[self.model.joint(w).id] for w in WHEEL_NAMES]
        self._wheel_dof = [self.model.jnt_dofadr[self.model.joint(w).id] for w in WHEEL_NAMES]
        self._wheel_body = [self.model.body(w).id for w in WHEEL_NAMES]
        self._wheel_geom = {self.model.geom(w).id: k for k, w in enumerate(WHEEL_NAMES)}
        self._front = self.model.body("front_axle").id
        self._rear = self.model.body("rear_axle").id
        # the robot's wheel loops: the fast model's gains and exact ZOH discretisation
        fa, fb, fc = speed_sensor_zoh(wheels.filter_cutoff, dt)
        self._filter = (fa, fb, fc)
        self._kp = np.array(wheels.k_c_si)
        self._ki = self._kp * wheels.pi_zero
        self._vsat = wheels.supply_voltage
        self._step = wheels.encoder_step
        self._rate_limit = deflection_rate_limit
        self._bend_gain = bend_feedback_gain
        self.reset()

    # ------------------------------------------------------------------ set-up
    def reset(self, pose: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Put the robot straight and at rest with O at ``pose`` = (x [m], y [m], phi [rad])."""
        x, y, phi = (float(v) for v in np.asarray(pose, dtype=np.float64))
        mujoco.mj_resetData(self.model, self.data)
        half = 0.5 * self.robot.frame.length
        # the front axle's midpoint sits l/2 ahead of O on the straight strip; settle the
        # contacts' static penetration so that the start is at rest
        self.data.qpos[0:3] = (x + half * math.cos(phi), y + half * math.sin(phi), self.robot.frame.wheel_radius)
        self.data.qpos[3:7] = (math.cos(phi / 2.0), 0.0, 0.0, math.sin(phi / 2.0))
        mujoco.mj_forward(self.model, self.data)
        self._settle()
        self.time = 0.0
        self._theta0 = np.array([self.data.qpos[i] for i in self._wheel_qpos])
        self.counts = np.zeros(4)
        self._xa = np.zeros((4, 2))
        self.sensed = np.zeros(4)
        self.integral = np.zeros(4)
        self.voltages = np.zeros(4)
        self.setpoints = np.zeros(4)
        self._mode = "motion"
        self._command = np.zeros(4)
        self._psi_ref = 0.0
        self._odo = [0.0, 0.0]  # odometry deflections (delta_f, delta_r) from encoder counts
        self._phi_unwrapped = self._chord_heading()
        self.slip_distance = np.zeros(4)

    def _settle(self) -> None:
        """Let the robot sink into its soft contacts with the motors off and the wheels held."""
        for _ in range(int(0.2 / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)
            for dof in self._wheel_dof:
                self.data.qvel[dof] = 0.0
            self.data.qvel[0:2] = 0.0
            self.data.qvel[3:6] = 0.0
        self.data.qvel[:] = 0.0
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ commands
    def command_motion(self, u: float, c: float) -> None:
        """Speed ``u`` [m/s] and equivalent curvature ``c`` [1/m] through the set-point generator (16)-(21)."""
        if not (math.isfinite(u) and abs(u) <= self.robot.max_speed):
            raise ValueError(f"u must be finite and within +/-{self.robot.max_speed:g} m/s, got {u!r}")
        if not (math.isfinite(c) and abs(c) <= self.robot.frame.c_max * (1.0 + 1e-12)):
            raise ValueError(f"c must be finite and within +/-{self.robot.frame.c_max:g} 1/m, got {c!r}")
        if self._mode == "wheels":
            self._psi_ref = 0.5 * (self._odo[0] - self._odo[1])  # start from the bend, as the fast model
        self._mode = "motion"
        self._command = np.array([u, c, 0.0, 0.0])

    def command_wheels(self, wheel_speeds: ArrayLike) -> None:
        """Four wheel-speed set-points [rad/s], ordered LF, RF, LR, RR."""
        w = np.asarray(wheel_speeds, dtype=np.float64).reshape(-1)
        if w.shape != (4,) or not np.all(np.isfinite(w)) or np.any(np.abs(w) > self.robot.max_wheel_speed):
            raise ValueError(
                f"wheel_speeds must be 4 finite values within +/-{self.robot.max_wheel_speed:g} rad/s, got {w!r}"
            )
        self._mode = "wheels"
        self._command = w.copy()

    # ------------------------------------------------------------------ the 1 kHz loop
    def _motion_setpoints(self) -> None:
        """(18)-(21) with the deflection rate limit, the chord feedforward and the bend feedback.

        The fast model's set-point generator (``cfr_gym.sim.kernels``), line for line: it is the
        robot's software, the same in both engines.
        """
        frame = self.robot.frame
        length, a, r = frame.length, frame.half_track, frame.wheel_radius
        u, c = self._command[0], self._command[1]
        psi_cmd = _deflection_for_curvature(c, length)
        max_dpsi = self._rate_limit * self.dt
        dpsi = min(max(psi_cmd - self._psi_ref, -max_dpsi), max_dpsi)
        self._psi_ref += dpsi
        psi = self._psi_ref
        cos_ref = math.cos(psi)
        c_ref = 2.0 * psi / (length * cos_ref)
        # bend feedback from the odometry deflections, with a deadband of one count's deflection
        deadband = r * self._step / (2.0 * a)
        bend_error = _deadband(psi - 0.5 * (self._odo[0] - self._odo[1]), deadband)
        s_shape = _deadband(0.5 * (self._odo[0] + self._odo[1]), deadband)
        psi_rate = dpsi / self.dt + self._bend_gain * bend_error
        turn = u * c_ref - self._bend_gain * s_shape  # (14)
        # (19) with the chord feedforward d' = l psi' (psi cos psi - sin psi) / psi^2
        factor = psi * (-1.0 / 3.0 + psi * psi / 30.0) if abs(psi) < 1e-3 else (psi * cos_ref - math.sin(psi)) / psi**2
        half_chord_rate = 0.5 * length * psi_rate * factor if self._chord_feedforward else 0.0
        speed_f = (u + half_chord_rate) / cos_ref
        speed_r = (u - half_chord_rate) / cos_ref
        wf, wr = turn + psi_rate, turn - psi_rate  # (20)
        self.setpoints[:] = (
            (speed_f - a * wf) / r,
            (speed_f + a * wf) / r,
            (speed_r - a * wr) / r,
            (speed_r + a * wr) / r,
        )  # (21)

    def _odometry_deflections(self, count_rates: FloatArray) -> None:
        """Advance the odometry deflections from one tick of encoder increments (midpoint rule)."""
        frame = self.robot.frame
        r, a, length = frame.wheel_radius, frame.half_track, frame.length
        uf = 0.5 * r * (count_rates[0] + count_rates[1])
        ur = 0.5 * r * (count_rates[2] + count_rates[3])
        wf = r * (count_rates[1] - count_rates[0]) / (2.0 * a)
        wr = r * (count_rates[3] - count_rates[2]) / (2.0 * a)
        df, dr = self._odo

        def rates(df: float, dr: float) -> tuple[float, float]:
            phi_rate = (uf * math.sin(df) - ur * math.sin(dr)) / _chord(df, dr, length)
            return wf - phi_rate, wr - phi_rate

        kf, kr = rates(df, dr)
        kf, kr = rates(df + 0.5 * self.dt * kf, dr + 0.5 * self.dt * kr)
        self._odo = [df + self.dt * kf, dr + self.dt * kr]

    def _tick(self) -> None:
        fa, fb, fc = self._filter
        if self._mode == "motion":
            self._motion_setpoints()
        else:
            self.setpoints[:] = self._command
        q = self.counts * self._step
        self.sensed = self._xa @ fc
        self._xa = self._xa @ fa.T + np.outer(q, fb)
        err = self.setpoints - self.sensed
        v_free = self._kp * err + self._ki * self.integral  # PI (99)
        v = np.clip(v_free, -self._vsat, self._vsat)
        # back-calculation anti-windup, tracking time K_P / K_I, as the fast model's loop
        self.integral += self.dt * (err + (v - v_free) / self._kp)
        # parked: a zero set-point on a nearly still wheel (under one count per 0.1 s) switches
        # its drive off and clears the integral, as the fast model's loop
        parked = (self.setpoints == 0.0) & (np.abs(self.sensed) < 10.0 * self._step)
        v[parked] = 0.0
        self.integral[parked] = 0.0
        self.voltages = v
        self.data.ctrl[:] = self.voltages
        mujoco.mj_step(self.model, self.data, nstep=self.settings.substeps)
        self._account_contacts(self.dt)
        theta = self.wheel_angles
        new_counts = np.floor(theta / self._step)
        self._odometry_deflections((new_counts - self.counts) * self._step / self.dt)
        self.counts = new_counts
        self.time += self.dt
        phi = self._chord_heading()
        self._phi_unwrapped += _wrap(phi - _wrap(self._phi_unwrapped))
        if np.any(np.abs(self.deflection) > self.robot.frame.deflection_stop):
            raise RuntimeError("a deflection passed the mechanical stop, which the MuJoCo model does not have")

    def advance(self, ticks: int = 1) -> None:
        """Run ``ticks`` control ticks (``ticks * dt`` seconds) under the last command."""
        for _ in range(int(ticks)):
            self._tick()
        if not np.all(np.isfinite(self.data.qpos)):
            raise FloatingPointError("MuJoCo state became non-finite")

    # ------------------------------------------------------------------ contacts
    def contact_forces(self) -> FloatArray:
        """Per wheel ``(normal, along the wheel, across the wheel)`` ground force [N], ``(4, 3)``."""
        out = np.zeros((4, 3))
        force = np.zeros(6)
        for i in range(self.data.ncon):
            contact = self.data.contact[i]
            k = self._wheel_geom.get(int(contact.geom1), self._wheel_geom.get(int(contact.geom2)))
            if k is None:
                continue
            mujoco.mj_contactForce(self.model, self.data, i, force)
            frame = contact.frame.reshape(3, 3)  # rows: normal, two tangents (world)
            tangential = force[1] * frame[1] + force[2] * frame[2]
            axle = self.data.xmat[self._front if k < 2 else self._rear].reshape(3, 3)
            forward = axle[:, 0]
            across = axle[:, 1]
            out[k] += (force[0], float(tangential @ forward), float(tangential @ across))
        return out

    def slip_velocities(self) -> FloatArray:
        """Per wheel, the floor-plane velocity of the wheel's material point at its contact [m/s], ``(4, 2)``."""
        out = np.zeros((4, 2))
        vel = np.zeros(6)
        r = self.robot.frame.wheel_radius
        for k, body in enumerate(self._wheel_body):
            mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
            # v + omega x (0, 0, -r): the velocity of the wheel's lowest point
            out[k] = (vel[3] - r * vel[1], vel[4] + r * vel[0])
        return out

    def _account_contacts(self, h: float) -> None:
        """Accumulate each contact's slip over a tick of ``h`` [s] (sampled at the tick's end)."""
        slip = self.slip_velocities()
        self.slip_distance += np.sqrt(slip[:, 0] ** 2 + slip[:, 1] ** 2) * h

    def traction_usage(self) -> FloatArray:
        """Per wheel, ground force in the floor plane over ``mu N`` (N the nominal m g / 4), now."""
        forces = self.contact_forces()
        return np.hypot(forces[:, 1], forces[:, 2]) / (self.mu * self.robot.frame.normal_load_per_wheel)

    # ------------------------------------------------------------------ readings
    def _axle_pose(self, body: int) -> tuple[float, float, float]:
        pos = self.data.xpos[body]
        mat = self.data.xmat[body].reshape(3, 3)
        return float(pos[0]), float(pos[1]), math.atan2(mat[1, 0], mat[0, 0])

    def _chord_heading(self) -> float:
        xf, yf, _ = self._axle_pose(self._front)
        xr, yr, _ = self._axle_pose(self._rear)
        return math.atan2(yf - yr, xf - xr)

    @property
    def true_pose(self) -> FloatArray:
        """O (the chord midpoint) and the chord heading (unwrapped): (x [m], y [m], phi [rad])."""
        xf, yf, _ = self._axle_pose(self._front)
        xr, yr, _ = self._axle_pose(self._rear)
        return np.array([0.5 * (xf + xr), 0.5 * (yf + yr), self._phi_unwrapped])

    @property
    def deflection(self) -> FloatArray:
        """(delta_f, delta_r) [rad]: each axle's heading relative to the chord."""
        phi = self._chord_heading()
        return np.array([_wrap(self._axle_pose(b)[2] - phi) for b in (self._front, self._rear)])

    @property
    def chord(self) -> float:
        """Distance between the axle midpoints [m]."""
        xf, yf, _ = self._axle_pose(self._front)
        xr, yr, _ = self._axle_pose(self._rear)
        return math.hypot(xf - xr, yf - yr)

    @property
    def wheel_angles(self) -> FloatArray:
        """Wheel angles since reset [rad], LF, RF, LR, RR."""
        return np.array([self.data.qpos[i] for i in self._wheel_qpos]) - self._theta0

    @property
    def wheel_speeds(self) -> FloatArray:
        """Wheel speeds [rad/s], LF, RF, LR, RR."""
        return np.array([self.data.qvel[i] for i in self._wheel_dof])

    @property
    def wheel_voltages(self) -> FloatArray:
        """Motor voltages of the last tick [V]."""
        return self.voltages.copy()

    @property
    def odometry_deflection(self) -> FloatArray:
        """Deflections the robot's odometry estimates from encoder counts [rad]."""
        return np.array(self._odo)


# ---------------------------------------------------------------------- side-by-side scenarios


@dataclass(frozen=True)
class Scenario:
    """A command sequence both engines run: ``phases`` of (duration [s], mode, command).

    ``mode`` is ``"motion"`` (command ``(u [m/s], c [1/m])``) or ``"wheels"`` (four set-points
    [rad/s], LF, RF, LR, RR).
    """

    name: str
    phases: tuple[tuple[float, str, tuple[float, ...]], ...]

    @property
    def duration(self) -> float:
        """Total simulated time [s]."""
        return sum(p[0] for p in self.phases)


def standard_scenarios(robot: RobotParams | None = None, duration: float = 10.0) -> dict[str, Scenario]:
    """The comparisons the fast model is checked on (all from rest, O at the origin, heading 0).

    * ``straight_full_voltage``: ``u = max_speed``, ``c = 0``: every wheel loop saturates at the
      supply voltage and each wheel runs up to what its motor gives;
    * ``turn_c_max``: ``u = 0.3 m/s``, ``c = c_max``: the frame bends at the rate limit to
      ``psi_max`` and the robot circles at its tightest turn;
    * ``turn_c_max_after_cruise``: 2 s straight at 0.15 m/s (a start gentle enough to roll at
      mu = 0.2), then ``c = c_max``: the wheels start to slide when the bend asks more than mu N;
    * ``s_bend_wheels``: in wheels mode both axles turn left relative to each other for 2 s
      (LF, RF, LR, RR = 3.5, 4.5, 3.5, 4.5 rad/s), bending the strip into an S, then all four at
      4 rad/s.
    """
    robot = robot if robot is not None else pctr_robot()
    u_max = robot.max_speed
    s_bend = min(2.0, duration)
    return {
        "straight_full_voltage": Scenario("straight_full_voltage", ((duration, "motion", (u_max, 0.0)),)),
        "turn_c_max": Scenario("turn_c_max", ((duration, "motion", (0.3, robot.frame.c_max)),)),
        "turn_c_max_after_cruise": Scenario(
            "turn_c_max_after_cruise",
            (
                (min(2.0, duration), "motion", (0.15, 0.0)),
                (duration - min(2.0, duration), "motion", (0.15, robot.frame.c_max)),
            ),
        ),
        "s_bend_wheels": Scenario(
            "s_bend_wheels",
            (
                (s_bend, "wheels", (3.5, 4.5, 3.5, 4.5)),
                (duration - s_bend, "wheels", (4.0, 4.0, 4.0, 4.0)),
            ),
        ),
    }


@dataclass(frozen=True)
class Trace:
    """What one engine did in a scenario, sampled every ``sample`` ticks.

    Attributes:
        time: [s] ``(n,)``.
        pose: O and the chord heading, ``(n, 3)`` [m, m, rad].
        deflection: ``(n, 2)`` (delta_f, delta_r) [rad].
        wheel_speeds: ``(n, 4)`` [rad/s].
        voltages: ``(n, 4)`` [V].
        slip_speed: ``(n, 4)`` speed of each contact over the floor [m/s].
        slip_distance: ``(n, 4)`` accumulated per-wheel slip [m].
    """

    time: FloatArray
    pose: FloatArray
    deflection: FloatArray
    wheel_speeds: FloatArray
    voltages: FloatArray
    slip_speed: FloatArray
    slip_distance: FloatArray

    def slip_onset(self, threshold: float) -> float:
        """First time [s] any contact slides faster than ``threshold`` [m/s]; ``inf`` if never."""
        hits = np.flatnonzero(np.max(self.slip_speed, axis=1) > threshold)
        return float(self.time[hits[0]]) if hits.size else math.inf


def run_mujoco(
    scenario: Scenario, robot: RobotParams, settings: EngineSettings | None = None, sample: int = 10
) -> Trace:
    """Run ``scenario`` on the MuJoCo robot; sample the readings every ``sample`` ticks."""
    engine = MujocoRobot(robot, settings)
    rows: dict[str, list[FloatArray]] = {k: [] for k in Trace.__dataclass_fields__}

    def record() -> None:
        rows["time"].append(np.array(engine.time))
        rows["pose"].append(engine.true_pose)
        rows["deflection"].append(engine.deflection)
        rows["wheel_speeds"].append(engine.wheel_speeds)
        rows["voltages"].append(engine.wheel_voltages)
        rows["slip_speed"].append(np.linalg.norm(engine.slip_velocities(), axis=1))
        rows["slip_distance"].append(engine.slip_distance.copy())

    record()
    for duration, mode, command in scenario.phases:
        if mode == "motion":
            engine.command_motion(*command)
        else:
            engine.command_wheels(command)
        for _ in range(round(duration / engine.dt / sample)):
            engine.advance(sample)
            record()
    return Trace(**{k: np.array(v) for k, v in rows.items()})


def run_fast(scenario: Scenario, robot: RobotParams, contact: str = "friction", sample: int = 10) -> Trace:
    """Run ``scenario`` on ``cfr_gym.sim.CFRSimulator`` with ``SimConfig(contact=contact)``."""
    from cfr_gym.sim import CFRSimulator, SimConfig

    sim = CFRSimulator(1, robot, SimConfig(contact=contact))
    sim.reset(np.zeros((1, 3)))
    rows: dict[str, list[FloatArray]] = {k: [] for k in Trace.__dataclass_fields__}

    def record() -> None:
        rows["time"].append(sim.time[0].copy())
        rows["pose"].append(sim.true_pose[0])
        rows["deflection"].append(sim.deflection[0])
        rows["wheel_speeds"].append(sim.wheel_speeds[0])
        rows["voltages"].append(sim.wheel_voltages[0])
        rows["slip_speed"].append(sim.wheel_slip_velocity[0])
        rows["slip_distance"].append(sim.wheel_slip_distance[0])

    record()
    for duration, mode, command in scenario.phases:
        if mode == "motion":
            sim.command_motion(np.array([command[0]]), np.array([command[1]]))
        else:
            sim.command_wheels(np.array([command]))
        for _ in range(round(duration / sim.dt / sample)):
            sim.advance(sample)
            record()
    return Trace(**{k: np.array(v) for k, v in rows.items()})
