"""A MuJoCo model of the PCTR: a second, independent engine (``SimConfig(engine="mujoco")``).

It serves twice: as the engine of :class:`MujocoSimulator`, which the envs run in place of the
fast kernel (``cfr_gym.sim.CFRSimulator``) when ``SimConfig(engine="mujoco")``, and as the
reference the fast kernel is checked against (``tests/sim/test_engine_agreement.py``,
``tools/engine_agreement.py``). MuJoCo is the ``mujoco`` extra (``pip install "cfr-gym[mujoco]"``),
imported only when a MuJoCo robot is built.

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
  ``cfr_gym.sim.sim_config``), and in ``(u, c)`` mode the set-point generator (16)-(21) with the
  bend feedback from odometry deflections. MuJoCo integrates the physics under the held
  voltages in several substeps per tick.

What the engine is *not* asked to reproduce: the mechanical deflection stop (0.9 rad; the runner
raises if a deflection passes it, since the chain has no equivalent).

Readings mirror ``CFRSimulator``: ``true_pose`` (the chord midpoint O and the chord heading),
``deflection`` (each axle's heading relative to the chord), ``wheel_speeds``, ``wheel_voltages``,
plus what only an engine with real contacts can report: per-wheel contact forces, slip velocity of
each contact (the wheel's material point at the contact relative to the floor) and slip distance.
:meth:`MujocoRobot.write_state` fills a state row of :mod:`cfr_gym.sim.layout` from them, which is
how :class:`MujocoSimulator` serves the envs; which readings compare with the fast model's and
which do not (traction usage and slip in slides): docs/benchmark.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from types import ModuleType

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from cfr_gym.model.parameters import STANDARD_GRAVITY, WHEEL_NAMES, RobotParams
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import layout

# the robot's software is the same in both engines: the set-point generator's helpers are the kernel's
from cfr_gym.sim.kernels import S_SHAPE_TIME, deflection_for_curvature
from cfr_gym.sim.kernels import _deadband as within_deadband
from cfr_gym.sim.sim_config import SimConfig, speed_sensor_zoh
from cfr_gym.sim.simulator import CFRSimulator

FloatArray = NDArray[np.float64]

_WHEEL_SIDE = (1.0, -1.0, 1.0, -1.0)  # LF, RF, LR, RR: left is +y in the axle frame
_WHEEL_MASS = 0.01  # [kg] of each wheel's own body (part of m/2 per axle, not extra)


MUJOCO_EXTRA_HINT = 'pip install "cfr-gym[mujoco]"'
"""How a user gets MuJoCo (the ``mujoco`` extra)."""


@nb.njit(cache=True)
def _add_wheel_contact_forces(
    geom: NDArray[np.int32], efc_address: NDArray[np.int32], frame: FloatArray, efc_force: FloatArray,
    xmat: FloatArray, wheel_of_geom: NDArray[np.int64], axle_of_wheel: NDArray[np.int64], out: FloatArray,
) -> None:  # fmt: skip
    """Add each wheel's ground force (normal, along, across the wheel) [N] over MuJoCo's contacts to ``out``.

    With the elliptic cone a contact's constraint forces are its (normal, tangent 1, tangent 2)
    components in the contact frame (as ``mj_contactForce`` returns them); the frame's rows are the
    normal and the two tangents in world axes, and the axle body's ``xmat`` columns its forward and
    left axes. Contacts of no wheel (the floor's entry is -1) or without forces are skipped.
    """
    for k in range(geom.shape[0]):
        wheel = max(wheel_of_geom[geom[k, 0]], wheel_of_geom[geom[k, 1]])
        address = efc_address[k]
        if wheel < 0 or address < 0:
            continue
        f1, f2 = efc_force[address + 1], efc_force[address + 2]
        tx = f1 * frame[k, 3] + f2 * frame[k, 6]
        ty = f1 * frame[k, 4] + f2 * frame[k, 7]
        tz = f1 * frame[k, 5] + f2 * frame[k, 8]
        b = axle_of_wheel[wheel]
        out[wheel, 0] += efc_force[address]
        out[wheel, 1] += tx * xmat[b, 0] + ty * xmat[b, 3] + tz * xmat[b, 6]
        out[wheel, 2] += tx * xmat[b, 1] + ty * xmat[b, 4] + tz * xmat[b, 7]


@cache
def _mujoco() -> ModuleType:
    """The ``mujoco`` module, imported on first use; without it one line naming the extra."""
    try:
        import mujoco
    except ImportError:
        raise ImportError(
            f"the MuJoCo engine needs the mujoco package, which is not installed: {MUJOCO_EXTRA_HINT}"
        ) from None
    return mujoco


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
    # the holding brakes: one joint lock per wheel, off until the firmware sets it (at the angle the
    # wheel has then), as stiff as the step allows so that a held wheel neither creeps nor toggles
    # a count (a dry joint friction or a damper let the bend relax by a count and release the brake)
    brakes = "".join(
        f'<joint name="brake_{WHEEL_NAMES[k]}" joint1="{WHEEL_NAMES[k]}" active="false" '
        f'solref="{2.0 * timestep:.17g} 1" solimp="0.9999 0.9999 0.001"/>'
        for k in range(4)
    )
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
  <equality>{brakes}</equality>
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


def odometry_tick(
    pose: tuple[float, float, float],
    deflection: tuple[float, float],
    uf: float,
    ur: float,
    wf: float,
    wr: float,
    length: float,
    stop: float,
    dt: float,
) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """One tick of the fast model's two-axle kinematics without side slip, as its odometry runs it.

    ``pose`` = (x [m], y [m], phi [rad]) of O and the chord, ``deflection`` = (delta_f, delta_r)
    [rad]; axle speeds ``uf, ur`` [m/s] and heading rates ``wf, wr`` [rad/s] held over the tick
    ``dt`` [s]. With the axle midpoints at ``O +/- (d/2) t``: ``phi' = (u_f sin delta_f - u_r sin
    delta_r) / d``, ``delta' = omega_axle - phi'`` (``cfr_gym.sim.kernels``): an explicit midpoint
    step for the deflections and the exact arc for the pose (the chord-frame velocity held while
    the chord turns at the midpoint rate). Deflections stop at ``+/- stop`` [rad], as the fast
    model's.
    """
    x, y, phi = pose
    df, dr = deflection
    turn0 = (uf * math.sin(df) - ur * math.sin(dr)) / _chord(df, dr, length)
    df_mid = df + 0.5 * dt * (wf - turn0)
    dr_mid = dr + 0.5 * dt * (wr - turn0)
    nf, nr = uf * math.sin(df_mid), ur * math.sin(dr_mid)
    tf, tr = uf * math.cos(df_mid), ur * math.cos(dr_mid)
    phi_rate = (nf - nr) / _chord(df_mid, dr_mid, length)
    v_t, v_n = 0.5 * (tf + tr), 0.5 * (nf + nr)
    h = 0.5 * dt * phi_rate
    arc = math.sin(h) / h if h != 0.0 else 1.0
    mid = phi + h
    x += dt * arc * (v_t * math.cos(mid) - v_n * math.sin(mid))
    y += dt * arc * (v_t * math.sin(mid) + v_n * math.cos(mid))
    df = min(max(df + dt * (wf - phi_rate), -stop), stop)
    dr = min(max(dr + dt * (wr - phi_rate), -stop), stop)
    return (x, y, phi + 2.0 * h), (df, dr)


class MujocoRobot:
    """One PCTR in MuJoCo with the robot's 1 kHz wheel loops; the reading names of ``CFRSimulator``.

    Args:
        robot: calibrated robot parameters (default the PCTR); ``robot.frame.friction_coefficient``
            is the floor's ``mu``.
        settings: how the robot is built in MuJoCo.
        config: the fast model's simulator settings whose robot software this runner shares: the
            control tick ``dt``, ``deflection_rate_limit``, ``bend_feedback_gain``,
            ``chord_feedforward`` and ``encoder_quantisation`` (default ``SimConfig()``).
    """

    def __init__(
        self,
        robot: RobotParams | None = None,
        settings: EngineSettings | None = None,
        config: SimConfig | None = None,
    ) -> None:
        mj = _mujoco()
        self.robot = robot if robot is not None else pctr_robot()
        self.settings = settings if settings is not None else EngineSettings()
        config = config if config is not None else SimConfig()
        dt = config.dt
        self._chord_feedforward = config.chord_feedforward
        self._quantise = config.encoder_quantisation
        self.dt = dt
        wheels, frame = self.robot.wheels, self.robot.frame
        if wheels.plant_gains is None or wheels.k_c_scale is None:
            raise ValueError("robot.wheels is not calibrated: use calibrate_wheel_loops() or pctr_robot()")
        self.mu = frame.friction_coefficient
        self.model = mj.MjModel.from_xml_string(build_mjcf(self.robot, self.mu, self.settings, dt))
        self.data = mj.MjData(self.model)
        self._wheel_qpos = [self.model.jnt_qposadr[self.model.joint(w).id] for w in WHEEL_NAMES]
        self._wheel_dof = [self.model.jnt_dofadr[self.model.joint(w).id] for w in WHEEL_NAMES]
        self._bend_qpos = [
            self.model.jnt_qposadr[self.model.joint(f"bend{i}").id] for i in range(self.settings.segments)
        ]
        self._bend_dof = [self.model.jnt_dofadr[self.model.joint(f"bend{i}").id] for i in range(self.settings.segments)]
        self._wheel_body = [self.model.body(w).id for w in WHEEL_NAMES]
        self._brake = [self.model.equality(f"brake_{w}").id for w in WHEEL_NAMES]
        self._wheel_of_geom = np.full(self.model.ngeom, -1)  # wheel index of each geom, -1 for the others
        for k, w in enumerate(WHEEL_NAMES):
            self._wheel_of_geom[self.model.geom(w).id] = k
        self._front = self.model.body("front_axle").id
        self._rear = self.model.body("rear_axle").id
        self._axle_of_wheel = np.array([self._front, self._front, self._rear, self._rear])
        self._wheel_qpos_index = np.array(self._wheel_qpos)
        self._wheel_dof_index = np.array(self._wheel_dof)
        motor = motor_constants(self.robot)
        self._torque_per_volt = np.array(motor.torque_per_volt)  # K [N m/V]
        self._damping = np.array(motor.damping)  # C [N m s/rad]
        # the robot's wheel loops: the fast model's gains and exact ZOH discretisation
        fa, fb, fc = speed_sensor_zoh(wheels.filter_cutoff, dt)
        self._filter = (fa, fb, fc)
        self._kp = np.array(wheels.k_c_si)
        self._ki = self._kp * wheels.pi_zero
        self._vsat = wheels.supply_voltage
        self._step = wheels.encoder_step
        self._rate_limit = config.deflection_rate_limit
        self._bend_gain = config.bend_feedback_gain
        # one count of one wheel turns its axle by this much; no deadband for an ideal encoder (as the fast model)
        self._bend_deadband = frame.wheel_radius * self._step / (2.0 * frame.half_track) if self._quantise else 0.0
        #: odometry's belief of each wheel's travel per count, relative to the truth (``set_odometry_scale``)
        self.odometry_scale = np.ones(4)
        self.reset()

    # ------------------------------------------------------------------ set-up
    def reset(self, pose: ArrayLike = (0.0, 0.0, 0.0), deflection: ArrayLike = (0.0, 0.0)) -> None:
        """Put the robot at rest with O at ``pose`` = (x [m], y [m], phi [rad]) and the chord heading phi.

        ``deflection`` = (delta_f, delta_r) [rad] bends the strip at the start (default straight):
        the hinge angles vary linearly along the strip (the moment of two end loads does) and
        are solved so that each axle's heading relative to the chord is the one asked for.
        Odometry starts at ``pose`` and ``deflection`` (the robot is told where it starts).
        """
        mj = _mujoco()
        x, y, phi = (float(v) for v in np.asarray(pose, dtype=np.float64))
        delta_f, delta_r = (float(v) for v in np.asarray(deflection, dtype=np.float64))
        mj.mj_resetData(self.model, self.data)
        hinges = self._hinges_for(delta_f, delta_r)
        o_local, chord_local = self._chain_geometry(hinges)[:2]
        # place the front axle so that O sits at (x, y) and the chord points along phi
        heading = phi - chord_local
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        front_x = x - (cos_h * o_local[0] - sin_h * o_local[1])
        front_y = y - (sin_h * o_local[0] + cos_h * o_local[1])
        self.data.qpos[0:3] = (front_x, front_y, self.robot.frame.wheel_radius)
        self.data.qpos[3:7] = (math.cos(heading / 2.0), 0.0, 0.0, math.sin(heading / 2.0))
        for address, angle in zip(self._bend_qpos, hinges, strict=True):
            self.data.qpos[address] = angle
        mj.mj_forward(self.model, self.data)
        self._settle(hinges)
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
        self._psi_ref = 0.5 * (delta_f - delta_r)
        self._odo = [delta_f, delta_r]  # odometry deflections (delta_f, delta_r) from encoder counts
        self._s_slow = 0.5 * (delta_f + delta_r)  # the S-shape estimate of the set-point generator
        self.odometry_pose = np.array([x, y, phi])  # odometry's O and chord heading [m, m, rad]
        self._phi_unwrapped = phi + _wrap(self._chord_heading() - phi)
        self.slip_distance = np.zeros(4)
        self.slip = np.zeros((4, 2))  # (along, across) each wheel, the last tick's end [m/s]
        self.tick_forces = self.contact_forces()
        self.peak_traction = np.zeros(4)
        self.distance = 0.0
        self.motor_work = 0.0  # [J] since reset, sum over the wheels of K V dTheta
        self.damping_loss = 0.0  # [J] sum over the wheels of C omega^2 dt
        self.friction_loss = 0.0  # [J] sum over the contacts of |F_t . sigma| dt
        self._o_last = self._o_position()
        self.speed_along_chord = 0.0
        self._instabilities = self._instability_warnings()

    def _chain_geometry(self, hinges: FloatArray) -> tuple[tuple[float, float], float, float, float]:
        """The straight-axle chain with ``hinges`` [rad], front axle at the origin heading 0.

        Returns (O, chord heading, delta_f, delta_r) [m, rad, rad, rad]: the hinges sit at the
        middles of ``segments`` equal parts of the strip (see :func:`build_mjcf`).
        """
        h = self.robot.frame.length / self.settings.segments
        px = py = theta = 0.0
        for i, q in enumerate(hinges):
            offset = h / 2.0 if i == 0 else h
            px -= offset * math.cos(theta)
            py -= offset * math.sin(theta)
            theta += float(q)
        px -= 0.5 * h * math.cos(theta)
        py -= 0.5 * h * math.sin(theta)
        chord = math.atan2(-py, -px)  # from the rear axle's midpoint to the front one's
        return (0.5 * px, 0.5 * py), chord, -chord, theta - chord

    def _hinges_for(self, delta_f: float, delta_r: float) -> FloatArray:
        """Hinge angles [rad], linear along the strip, giving the deflections (delta_f, delta_r) [rad]."""
        n = self.settings.segments
        ramp = (np.arange(n) + 0.5) / n - 0.5
        if delta_f == 0.0 and delta_r == 0.0:
            return np.zeros(n)
        # total turn delta_r - delta_f spread evenly; the ramp makes the S-shape delta_f + delta_r
        params = np.array([(delta_r - delta_f) / n, -6.0 * (delta_f + delta_r) / n])
        target = np.array([delta_f, delta_r])

        def residual(v: FloatArray) -> FloatArray:
            _, _, df, dr = self._chain_geometry(v[0] + v[1] * ramp)
            return np.array([df, dr]) - target

        for _ in range(30):
            res = residual(params)
            if np.max(np.abs(res)) < 1e-13:
                break
            jac = np.empty((2, 2))
            for k in range(2):
                probe = params.copy()
                probe[k] += 1e-7
                jac[:, k] = (residual(probe) - res) / 1e-7
            params = params - np.linalg.solve(jac, res)
        else:
            raise ValueError(f"no strip shape of {n} hinges gives deflections ({delta_f!r}, {delta_r!r}) rad")
        return params[0] + params[1] * ramp

    def _settle(self, hinges: FloatArray) -> None:
        """Let the robot sink into its soft contacts (height only): motors off, pose, wheels and strip held."""
        mj = _mujoco()
        target_xy = self.data.qpos[0:2].copy()
        target_attitude = self.data.qpos[3:7].copy()
        for _ in range(int(0.2 / self.model.opt.timestep)):
            mj.mj_step(self.model, self.data)
            for dof in self._wheel_dof:
                self.data.qvel[dof] = 0.0
            for address, dof, angle in zip(self._bend_qpos, self._bend_dof, hinges, strict=True):
                self.data.qpos[address] = angle
                self.data.qvel[dof] = 0.0
            self.data.qpos[0:2] = target_xy
            self.data.qpos[3:7] = target_attitude
            self.data.qvel[0:2] = 0.0
            self.data.qvel[3:6] = 0.0
        self.data.qvel[:] = 0.0
        mj.mj_forward(self.model, self.data)

    # ------------------------------------------------------------------ commands
    def command_motion(self, u: float, c: float) -> None:
        """Speed ``u`` [m/s] and equivalent curvature ``c`` [1/m] through the set-point generator (16)-(21)."""
        if not (math.isfinite(u) and abs(u) <= self.robot.max_speed):
            raise ValueError(f"u must be finite and within +/-{self.robot.max_speed:g} m/s, got {u!r}")
        if not (math.isfinite(c) and abs(c) <= self.robot.frame.c_max * (1.0 + 1e-12)):
            raise ValueError(f"c must be finite and within +/-{self.robot.frame.c_max:g} 1/m, got {c!r}")
        if self._mode == "wheels":
            self._psi_ref = 0.5 * (self._odo[0] - self._odo[1])  # start from the bend, as the fast model
            self._s_slow = 0.5 * (self._odo[0] + self._odo[1])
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
        psi_cmd = deflection_for_curvature(c, length)
        max_dpsi = self._rate_limit * self.dt
        dpsi = min(max(psi_cmd - self._psi_ref, -max_dpsi), max_dpsi)
        self._psi_ref += dpsi
        psi = self._psi_ref
        cos_ref = math.cos(psi)
        c_ref = 2.0 * psi / (length * cos_ref)
        # bend feedback from the odometry deflections, with a deadband of one count's deflection
        deadband = self._bend_deadband
        bend_error = within_deadband(psi - 0.5 * (self._odo[0] - self._odo[1]), deadband)
        s_shape = within_deadband(0.5 * (self._odo[0] + self._odo[1]), deadband)
        psi_rate = dpsi / self.dt + self._bend_gain * bend_error
        turn = u * c_ref - self._bend_gain * s_shape  # (14)
        # (19) with the chord feedforward d' = l psi' (psi cos psi - sin psi) / psi^2
        factor = psi * (-1.0 / 3.0 + psi * psi / 30.0) if abs(psi) < 1e-3 else (psi * cos_ref - math.sin(psi)) / psi**2
        half_chord_rate = 0.5 * length * psi_rate * factor if self._chord_feedforward else 0.0
        if self._chord_feedforward:  # each axle over the cosine of its deflection, psi_ref +- the slow S
            self._s_slow += self.dt / S_SHAPE_TIME * (0.5 * (self._odo[0] + self._odo[1]) - self._s_slow)
            tilt = self._s_slow * math.sin(psi)
            speed_f = (u + half_chord_rate) / (cos_ref - tilt)
            speed_r = (u - half_chord_rate) / (cos_ref + tilt)
        else:
            speed_f = speed_r = u / cos_ref
        wf, wr = turn + psi_rate, turn - psi_rate  # (20)
        self.setpoints[:] = (
            (speed_f - a * wf) / r,
            (speed_f + a * wf) / r,
            (speed_r - a * wr) / r,
            (speed_r + a * wr) / r,
        )  # (21)

    def _park_wheels(self, voltages: FloatArray) -> FloatArray:
        """The firmware's parked-wheel logic, in this one place: ``voltages`` [V] with parked wheels at 0 V.

        A zero set-point on a nearly still wheel (sensed under one count per 0.1 s) sets its holding
        brake (a joint lock at the wheel's angle), switches its drive off and clears its PI integral,
        as the fast model's loop (``cfr_gym.sim.kernels``); the next non-zero set-point releases it.
        The lock holds whatever the load: the fast model's brake limit
        (``WheelLoopParams.holding_brake_torque``, 2 N m) is above what the envs' loads ask of it.
        """
        brake = self.robot.wheels.holding_brake_torque > 0.0
        parked = (self.setpoints == 0.0) & (np.abs(self.sensed) < 10.0 * self._step) & brake
        self.integral[parked] = 0.0
        for k in range(4):
            lock = self._brake[k]
            if parked[k] and not self.data.eq_active[lock]:
                self.model.eq_data[lock, 0] = self.data.qpos[self._wheel_qpos[k]]  # q = c0: held here
            self.data.eq_active[lock] = bool(parked[k])
        return np.where(parked, 0.0, voltages)

    def _odometry_tick(self, count_rates: FloatArray) -> None:
        """Advance odometry's pose and deflections by one tick of encoder increments [rad/s].

        The fast model's odometry (:func:`odometry_tick`, the kinematics of ``cfr_gym.sim.kernels``)
        on the counts, each wheel's travel scaled by :attr:`odometry_scale`.
        """
        if not np.any(count_rates):
            return  # a tick without a count changes nothing, exactly (the fast model skips it too)
        frame = self.robot.frame
        r, a = frame.wheel_radius, frame.half_track
        rates = count_rates * self.odometry_scale
        uf = 0.5 * r * (rates[0] + rates[1])
        ur = 0.5 * r * (rates[2] + rates[3])
        wf = r * (rates[1] - rates[0]) / (2.0 * a)
        wr = r * (rates[3] - rates[2]) / (2.0 * a)
        pose, deflections = odometry_tick(
            (float(self.odometry_pose[0]), float(self.odometry_pose[1]), float(self.odometry_pose[2])),
            (self._odo[0], self._odo[1]), uf, ur, wf, wr, frame.length, frame.deflection_stop, self.dt,
        )  # fmt: skip
        self.odometry_pose = np.array(pose)
        self._odo = [deflections[0], deflections[1]]

    def _tick(self) -> None:
        mj = _mujoco()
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
        self.voltages = self._park_wheels(v)
        self.data.ctrl[:] = self.voltages
        # the voltages are held over the substeps; the contact forces are averaged over them
        forces = np.zeros((4, 3))
        h = self.model.opt.timestep
        angle = self.data.qpos[self._wheel_qpos_index]
        for _ in range(self.settings.substeps):
            mj.mj_step(self.model, self.data)
            self._add_contact_forces(forces)
            # the energy books of the fast model: the motor torques' work K V dTheta, the loss C omega^2 dt
            new_angle = self.data.qpos[self._wheel_qpos_index]
            speed = self.data.qvel[self._wheel_dof_index]
            self.motor_work += float(np.sum(self._torque_per_volt * self.voltages * (new_angle - angle)))
            self.damping_loss += float(np.sum(self._damping * speed * speed)) * h
            angle = new_angle
        self.tick_forces = forces / self.settings.substeps
        self.peak_traction = np.maximum(self.peak_traction, self._traction_usage(self.tick_forces))
        self._account_contacts(self.dt)
        # friction's work: the tick's mean ground force in the floor plane against the contact's slip
        power = self.tick_forces[:, 1] * self.slip[:, 0] + self.tick_forces[:, 2] * self.slip[:, 1]
        self.friction_loss += float(np.sum(np.abs(power))) * self.dt
        theta = self.wheel_angles
        new_counts = np.floor(theta / self._step) if self._quantise else theta / self._step
        self._odometry_tick((new_counts - self.counts) * self._step / self.dt)
        self.counts = new_counts
        self.time += self.dt
        xf, yf, heading_f = self._axle_pose(self._front)
        xr, yr, heading_r = self._axle_pose(self._rear)
        phi = math.atan2(yf - yr, xf - xr)  # the chord heading
        self._phi_unwrapped += _wrap(phi - _wrap(self._phi_unwrapped))
        o_now = (0.5 * (xf + xr), 0.5 * (yf + yr))
        self.distance += math.hypot(o_now[0] - self._o_last[0], o_now[1] - self._o_last[1])
        self._o_last = o_now
        stop = self.robot.frame.deflection_stop
        if abs(_wrap(heading_f - phi)) > stop or abs(_wrap(heading_r - phi)) > stop:
            raise RuntimeError(
                "a deflection passed the mechanical stop "
                f"(+/-{self.robot.frame.deflection_stop:g} rad), which the MuJoCo model does not have"
            )

    def advance(self, ticks: int = 1) -> None:
        """Run ``ticks`` control ticks (``ticks * dt`` seconds) under the last command.

        Raises ``FloatingPointError`` when MuJoCo's state goes non-finite or MuJoCo reports an
        unstable position, velocity or acceleration (it would otherwise reset the robot silently).
        """
        self.peak_traction = np.zeros(4)
        for _ in range(int(ticks)):
            self._tick()
        if self._instability_warnings() != self._instabilities:
            raise FloatingPointError("MuJoCo's state became non-finite or huge (the simulation is unstable)")
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            raise FloatingPointError("MuJoCo state became non-finite")
        velocity = self._o_velocity()
        phi = self._chord_heading()
        self.speed_along_chord = float(velocity[0] * math.cos(phi) + velocity[1] * math.sin(phi))

    def _instability_warnings(self) -> int:
        """How often MuJoCo found a non-finite or huge position, velocity or acceleration (it then resets its data)."""
        mj = _mujoco()
        kinds = (mj.mjtWarning.mjWARN_BADQPOS, mj.mjtWarning.mjWARN_BADQVEL, mj.mjtWarning.mjWARN_BADQACC)
        return sum(int(self.data.warning[kind].number) for kind in kinds)

    # ------------------------------------------------------------------ contacts
    def contact_forces(self) -> FloatArray:
        """Per wheel ``(normal, along the wheel, across the wheel)`` ground force [N], ``(4, 3)``, now.

        In a slide MuJoCo's normal forces chatter from substep to substep (0 to 26 times the
        static load with 1 ms contacts): :attr:`tick_forces` is the mean over a tick's substeps.
        """
        out = np.zeros((4, 3))
        self._add_contact_forces(out)
        return out

    def _add_contact_forces(self, out: FloatArray) -> None:
        """Add the per-wheel ground forces now (see :meth:`contact_forces`) to ``out`` ``(4, 3)`` [N]."""
        data = self.data
        if data.ncon == 0:
            return
        contacts = data.contact
        _add_wheel_contact_forces(
            contacts.geom, contacts.efc_address, contacts.frame, data.efc_force, data.xmat,
            self._wheel_of_geom, self._axle_of_wheel, out,
        )  # fmt: skip

    def slip_velocities(self) -> FloatArray:
        """Per wheel, the floor-plane (world) velocity of the wheel's point at its contact [m/s], ``(4, 2)``."""
        mj = _mujoco()
        out = np.zeros((4, 2))
        vel = np.zeros(6)
        r = self.robot.frame.wheel_radius
        for k, body in enumerate(self._wheel_body):
            mj.mj_objectVelocity(self.model, self.data, mj.mjtObj.mjOBJ_BODY, body, vel, 0)
            # v + omega x (0, 0, -r): the velocity of the wheel's lowest point
            out[k] = (vel[3] - r * vel[1], vel[4] + r * vel[0])
        return out

    def _account_contacts(self, h: float) -> None:
        """Accumulate each contact's slip over a tick of ``h`` [s] (sampled at the tick's end)."""
        slip = self.slip_velocities()
        self.slip_distance += np.sqrt(slip[:, 0] ** 2 + slip[:, 1] ** 2) * h
        axes = self.data.xmat[self._axle_of_wheel].reshape(4, 3, 3)  # columns: forward, left, up (world)
        self.slip[:, 0] = slip[:, 0] * axes[:, 0, 0] + slip[:, 1] * axes[:, 1, 0]
        self.slip[:, 1] = slip[:, 0] * axes[:, 0, 1] + slip[:, 1] * axes[:, 1, 1]

    def _traction_usage(self, forces: FloatArray) -> FloatArray:
        """Per wheel, the share of its friction circle that ``forces`` ``(4, 3)`` [N] use: ``|F_t| / (mu N)``.

        ``N`` is the wheel's own normal force in ``forces``, not the nominal ``m g / 4``: while the
        robot rolls the two are equal (measured: within 0.1 % on straight runs and turns up to
        c_max), and in a slide MuJoCo's normal force chatters (0 to 10 times the static load in a
        tick, 0 to 26 in a 1 ms contact's substep) while ``|F_t| <= mu N`` holds at every instant,
        so the ratio reads the slide (1) and not the chatter. A wheel off the ground uses none (0).
        """
        normal = forces[:, 0]
        tangential = np.hypot(forces[:, 1], forces[:, 2])
        return np.divide(tangential, self.mu * normal, out=np.zeros(4), where=normal > 0.0)

    def traction_usage(self) -> FloatArray:
        """Per wheel, the share of its friction circle the ground forces use now (see :meth:`_traction_usage`)."""
        return self._traction_usage(self.contact_forces())

    # ------------------------------------------------------------------ readings
    def _axle_pose(self, body: int) -> tuple[float, float, float]:
        pos = self.data.xpos[body]
        mat = self.data.xmat[body].reshape(3, 3)
        return float(pos[0]), float(pos[1]), math.atan2(mat[1, 0], mat[0, 0])

    def _chord_heading(self) -> float:
        xf, yf, _ = self._axle_pose(self._front)
        xr, yr, _ = self._axle_pose(self._rear)
        return math.atan2(yf - yr, xf - xr)

    def _o_position(self) -> tuple[float, float]:
        front, rear = self.data.xpos[self._front], self.data.xpos[self._rear]
        return 0.5 * float(front[0] + rear[0]), 0.5 * float(front[1] + rear[1])

    def _o_velocity(self) -> FloatArray:
        """Floor-plane velocity of O, the mean of the axle midpoints' velocities [m/s]."""
        mj = _mujoco()
        out = np.zeros(2)
        vel = np.zeros(6)
        for body in (self._front, self._rear):
            mj.mj_objectVelocity(self.model, self.data, mj.mjtObj.mjOBJ_BODY, body, vel, 0)
            out += 0.5 * vel[3:5]
        return out

    @property
    def true_pose(self) -> FloatArray:
        """O (the chord midpoint) and the chord heading (unwrapped): (x [m], y [m], phi [rad])."""
        x, y = self._o_position()
        return np.array([x, y, self._phi_unwrapped])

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

    def write_state(self, row: FloatArray) -> None:
        """Fill a state row in the layout of :mod:`cfr_gym.sim.layout` with this robot's readings.

        Every column the readers and ``CFRSimulator``'s properties read; where MuJoCo's physics
        has no counterpart of a fast-model quantity the column holds the nearest physical one:

        * ``TRUE_SPEED``: the velocity of O (the mean of the axle midpoints') along the chord,
          which is the fast model's ``(u_f cos delta_f + u_r cos delta_r) / 2`` when the wheels roll;
        * ``PEAK_TRACTION``: the largest, over the advance, of each wheel's ground force in the
          floor plane over ``mu N`` (both averaged over the tick's substeps, ``N`` the wheel's own
          normal force: :meth:`_traction_usage`). While the wheels roll this is the fast model's
          reading; in a slide the fast model reports the force *rolling would need* (above 1),
          MuJoCo's ground gives at most ``mu N`` and the reading is 1: not comparable there;
        * ``SLIP_DISTANCE``: the mean over the four contacts of the distance slid, as the fast
          model's; ``CHORD_MISMATCH_RATE`` and ``CHORD_MISMATCH_DISTANCE`` are 0: a chain of rigid
          bodies has no kinematic mismatch to bookkeep;
        * ``MOTOR_WORK``, ``DAMPING_LOSS``: ``K V dTheta`` and ``C omega^2 dt`` summed over the
          wheels and MuJoCo's substeps; ``FRICTION_LOSS``: ``|F_t . sigma| dt`` summed over the
          contacts, the tick's mean ground force against the contact's slip at the tick's end
          (creeping contacts add a little, the fast model counts sliding contacts only), so that
          ``CFRSimulator.energy`` reads this engine's books too;
        * ``PSI_REF``, the filter states, the PI integrals: the firmware's own.
        """
        pose = self.true_pose
        deflection = self.deflection
        row[layout.X], row[layout.Y], row[layout.PHI] = pose
        row[layout.DELTA_F], row[layout.DELTA_R] = deflection
        row[layout.ODO_X], row[layout.ODO_Y], row[layout.ODO_PHI] = self.odometry_pose
        row[layout.ODO_DELTA_F], row[layout.ODO_DELTA_R] = self._odo
        row[layout.WHEEL_ANGLE : layout.WHEEL_ANGLE + 4] = self.wheel_angles
        row[layout.WHEEL_SPEED : layout.WHEEL_SPEED + 4] = self.wheel_speeds
        row[layout.ENCODER_COUNT : layout.ENCODER_COUNT + 4] = self.counts
        row[layout.FILTER_STATE_A : layout.FILTER_STATE_A + 4] = self._xa[:, 0]
        row[layout.FILTER_STATE_B : layout.FILTER_STATE_B + 4] = self._xa[:, 1]
        row[layout.PI_INTEGRAL : layout.PI_INTEGRAL + 4] = self.integral
        row[layout.VOLTAGE : layout.VOLTAGE + 4] = self.voltages
        row[layout.SENSED_SPEED : layout.SENSED_SPEED + 4] = self.sensed
        row[layout.SETPOINT : layout.SETPOINT + 4] = self.setpoints
        row[layout.PEAK_TRACTION : layout.PEAK_TRACTION + 4] = self.peak_traction
        # after wheel-mode ticks a later (u, c) command starts from the odometry bend, as in the fast model
        bend = 0.5 * (self._odo[0] - self._odo[1])
        row[layout.PSI_REF] = bend if self._mode == "wheels" else self._psi_ref
        row[layout.S_SHAPE_SLOW] = self._s_slow
        row[layout.CHORD_MISMATCH_RATE] = 0.0
        row[layout.CHORD_MISMATCH_DISTANCE] = 0.0
        row[layout.SLIP_DISTANCE] = float(np.mean(self.slip_distance))
        row[layout.MOTOR_WORK] = self.motor_work
        row[layout.DAMPING_LOSS] = self.damping_loss
        row[layout.FRICTION_LOSS] = self.friction_loss
        frame = self.robot.frame
        r, length = frame.wheel_radius, frame.length
        u_f = 0.5 * r * (self.sensed[0] + self.sensed[1])
        u_r = 0.5 * r * (self.sensed[2] + self.sensed[3])
        row[layout.MEASURED_U] = 0.5 * (u_f * math.cos(self._odo[0]) + u_r * math.cos(self._odo[1]))
        psi_hat = 0.5 * (self._odo[0] - self._odo[1])
        row[layout.MEASURED_C] = 2.0 * psi_hat / (length * math.cos(psi_hat))
        row[layout.TIME] = self.time
        row[layout.DISTANCE] = self.distance
        row[layout.SLIP_ALONG : layout.SLIP_ALONG + 4] = self.slip[:, 0]
        row[layout.SLIP_ACROSS : layout.SLIP_ACROSS + 4] = self.slip[:, 1]
        row[layout.WHEEL_SLIP_DISTANCE : layout.WHEEL_SLIP_DISTANCE + 4] = self.slip_distance
        row[layout.TRUE_SPEED] = self.speed_along_chord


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


# ---------------------------------------------------------------------- the engine behind the envs


class MujocoSimulator(CFRSimulator):
    """``CFRSimulator``'s interface on the MuJoCo robot: what ``SimConfig(engine="mujoco")`` runs.

    Commands are checked exactly as the fast simulator checks them (same errors); the state rows
    keep the layout of :mod:`cfr_gym.sim.layout`, filled after every reset and advance from the
    MuJoCo robot by :meth:`MujocoRobot.write_state`, so the envs' task kernels, observations,
    rewards and success tests read them unchanged. ``N > 1`` runs ``N`` independent MuJoCo
    robots one after another (a vector env works, at ``N`` times the cost of one).

    What differs from the fast simulator:

    * parameters: a robot given new :class:`RobotParams` (randomisation) gets a new MuJoCo model
      and must be :meth:`reset` before it advances again (``RobotBatch`` always resets it);
    * ``SimConfig(wheel_dynamics=False)`` (ideal wheels without motors) and
      ``SimConfig(contact="rolling")`` (wheels that never slide) have no MuJoCo counterpart and
      are refused; ``deflection_rate_limit``, ``bend_feedback_gain``, ``chord_feedforward``,
      ``encoder_quantisation`` and ``dt`` are the firmware's and apply;
    * a deflection past the mechanical stop raises ``RuntimeError`` (the strip has no stop);
    * a non-finite state, or MuJoCo reporting an unstable acceleration, raises ``FloatingPointError``.

    Args:
        num_robots: ``N`` (>= 1).
        robot: the robot parameters, shared by all robots; default the PCTR.
        config: simulator settings (``engine`` is not read here: this class is the MuJoCo engine).
        settings: how the robot is built in MuJoCo (segments, substeps, contact softness).
    """

    def __init__(
        self,
        num_robots: int = 1,
        robot: RobotParams | None = None,
        config: SimConfig | None = None,
        settings: EngineSettings | None = None,
    ) -> None:
        super().__init__(num_robots, robot, config)
        if not self.config.wheel_dynamics:
            raise ValueError(
                "SimConfig.wheel_dynamics=False (ideal wheels) has no MuJoCo counterpart: MuJoCo's wheels are "
                "driven by their motors; use engine='fast' for ideal wheels"
            )
        if self.config.contact != "friction":
            raise ValueError(
                f"SimConfig.contact={self.config.contact!r} has no MuJoCo counterpart: MuJoCo's contacts are "
                "friction-limited; use engine='fast' for the rolling ablation"
            )
        self.settings = settings if settings is not None else EngineSettings()
        if not isinstance(self.settings, EngineSettings):
            raise ValueError(f"settings must be an EngineSettings, got {type(self.settings).__name__}")
        self._engines = [MujocoRobot(r, self.settings, self.config) for r in self._robots]
        self._needs_reset = np.zeros(self.num_robots, dtype=bool)
        for i, engine in enumerate(self._engines):
            engine.write_state(self._state[i])

    def set_robot_params(self, robots: RobotParams | Sequence[RobotParams], indices: ArrayLike | None = None) -> None:
        """As :meth:`CFRSimulator.set_robot_params`; a robot whose parameters change gets a new MuJoCo model
        and must be reset before it advances."""
        super().set_robot_params(robots, indices)
        for i in self._indices(indices):
            if self._robots[i] != self._engines[i].robot:
                scale = self._engines[i].odometry_scale
                self._engines[i] = MujocoRobot(self._robots[i], self.settings, self.config)
                self._engines[i].odometry_scale = scale
                self._needs_reset[i] = True

    def set_odometry_scale(self, scale: ArrayLike, indices: ArrayLike | None = None) -> None:
        """As :meth:`CFRSimulator.set_odometry_scale` (the same range and error)."""
        super().set_odometry_scale(scale, indices)
        for i in self._indices(indices):
            columns = [layout.WHEEL_PARAMS + w * layout.WHEEL_PARAM_SIZE + layout.ODOMETRY_SCALE for w in range(4)]
            self._engines[i].odometry_scale = self._params[i, columns].copy()

    def reset(
        self, poses: ArrayLike | None = None, indices: ArrayLike | None = None, deflections: ArrayLike | None = None
    ) -> None:
        """As :meth:`CFRSimulator.reset`: robots ``indices`` at rest at ``poses`` ``(n, 3)`` [m, m, rad],
        bent to ``deflections`` ``(n, 2)`` [rad] (default straight); odometry starts at the request.

        The MuJoCo robot first sinks into its soft contacts (0.2 s with its wheels and strip held),
        so its true pose differs from the request by that settling (micrometres).
        """
        super().reset(poses, indices, deflections)  # validates, and writes the request into the rows
        for i in self._indices(indices):
            row = self._state[i]
            pose = row[layout.X : layout.PHI + 1].copy()
            bend = row[layout.DELTA_F : layout.DELTA_R + 1].copy()
            self._engines[i].reset(pose, bend)
            self._engines[i].write_state(row)
            self._needs_reset[i] = False

    def advance(self, ticks: int = 1) -> None:
        """Run every robot ``ticks`` ticks (``ticks * dt`` seconds) under the last command, one robot after another."""
        if isinstance(ticks, bool) or not isinstance(ticks, int | np.integer) or ticks < 0:
            raise ValueError(f"ticks must be an integer >= 0, got {ticks!r}")
        stale = np.flatnonzero(self._needs_reset)
        if stale.size:
            raise RuntimeError(f"robot(s) {stale.tolist()} got new parameters: reset them before advancing")
        if ticks == 0:
            return
        bad = []
        for i, engine in enumerate(self._engines):
            command = self._commands[i]
            if self._mode == layout.MODE_MOTION:
                engine.command_motion(float(command[0]), float(command[1]))
            else:
                engine.command_wheels(command)
            try:
                engine.advance(int(ticks))
            except FloatingPointError:
                bad.append(i)
                continue
            engine.write_state(self._state[i])
            if not np.all(np.isfinite(self._state[i])):
                bad.append(i)
        if bad:
            raise FloatingPointError(f"simulator state became non-finite for robot(s) {bad} (MuJoCo engine)")
