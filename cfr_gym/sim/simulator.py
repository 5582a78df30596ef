"""The batch-first 1 kHz simulator of N compliant-framed robots.

    sim = CFRSimulator(num_robots=8)
    sim.reset(poses=np.zeros((8, 3)))
    sim.command_motion(u=np.full(8, 0.3), c=np.full(8, 1.0))
    sim.advance(50)                      # 50 ticks = 50 ms
    sim.true_pose, sim.odometry_pose, sim.measured_speed, sim.traction_usage

One code path serves one robot (N = 1, one env) and a batch (a vector env): the compiled kernel
in :mod:`cfr_gym.sim.kernels`. Every command is checked before it reaches the kernel: a
non-finite or out-of-range value raises ``ValueError`` naming it; nothing is clipped. A state
that goes non-finite raises ``FloatingPointError``, so no NaN ever leaves the simulator.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import set_num_threads
from numpy.typing import ArrayLike, NDArray

from cfr_gym.model.parameters import WHEEL_NAMES, RobotParams
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import kernels, layout
from cfr_gym.sim.sim_config import SimConfig, numba_threads, pack_params

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


ROW_READINGS: dict[str, tuple[int, int]] = {
    "time": (layout.TIME, 0),
    "true_pose": (layout.X, 3),
    "deflection": (layout.DELTA_F, 2),
    "true_speed": (layout.TRUE_SPEED, 0),
    "odometry_pose": (layout.ODO_X, 3),
    "odometry_deflection": (layout.ODO_DELTA_F, 2),
    "measured_speed": (layout.MEASURED_U, 0),
    "measured_curvature": (layout.MEASURED_C, 0),
    "wheel_speeds": (layout.WHEEL_SPEED, 4),
    "sensed_wheel_speeds": (layout.SENSED_SPEED, 4),
    "wheel_setpoints": (layout.SETPOINT, 4),
    "wheel_angles": (layout.WHEEL_ANGLE, 4),
    "wheel_voltages": (layout.VOLTAGE, 4),
    "traction_usage": (layout.PEAK_TRACTION, 4),
    "wheel_slip_velocity": (layout.SLIP_ALONG, 4),  # |(along, across)|, computed
    "wheel_slip_distance": (layout.WHEEL_SLIP_DISTANCE, 4),
    "chord_mismatch_rate": (layout.CHORD_MISMATCH_RATE, 0),
    "chord_mismatch_distance": (layout.CHORD_MISMATCH_DISTANCE, 0),
    "slip_distance": (layout.SLIP_DISTANCE, 0),
    "distance_travelled": (layout.DISTANCE, 0),
}
"""The float readings :meth:`CFRSimulator.row_readings` offers for one robot: (first column, width; 0 = a scalar)."""


class CFRSimulator:
    """N compliant-framed robots, each with four wheel loops, quantised encoders and odometry.

    Args:
        num_robots: batch size ``N`` (>= 1).
        robot: the robot parameters (calibrated wheel loops), shared by all robots; default the PCTR.
            Per-robot parameters (randomisation) are set with :meth:`set_robot_params`.
        config: simulator settings (tick, ideal wheels or encoders, ...).
    """

    def __init__(self, num_robots: int = 1, robot: RobotParams | None = None, config: SimConfig | None = None) -> None:
        if isinstance(num_robots, bool) or not isinstance(num_robots, int | np.integer) or num_robots < 1:
            raise ValueError(f"num_robots must be an integer >= 1, got {num_robots!r}")
        self.num_robots = int(num_robots)
        self.config = config if config is not None else SimConfig()
        if not isinstance(self.config, SimConfig):
            raise ValueError(f"config must be a SimConfig, got {type(self.config).__name__}")
        base = robot if robot is not None else pctr_robot()
        self._robots: list[RobotParams] = [base] * self.num_robots
        self._params = np.empty((self.num_robots, layout.PARAM_SIZE))
        self._params[:] = pack_params(base, self.config)
        self._state = np.zeros((self.num_robots, layout.STATE_SIZE))
        self._commands = np.zeros((self.num_robots, 4))
        self._mode = layout.MODE_MOTION
        threaded = self.config.threads != 1 and self.num_robots >= self.config.parallel_threshold
        self._advance = kernels.advance_parallel if threaded else kernels.advance_serial
        # threads=0 means all of numba's; numba's own setting is per calling thread, so set at each call
        self._threads = (self.config.threads or numba_threads()) if threaded else 1

    # ----------------------------------------------------------------- set-up
    @property
    def dt(self) -> float:
        """Physics tick [s]."""
        return self.config.dt

    def robot_params(self, index: int = 0) -> RobotParams:
        """Parameters of robot ``index``."""
        return self._robots[index]

    def set_robot_params(self, robots: RobotParams | Sequence[RobotParams], indices: ArrayLike | None = None) -> None:
        """Give robots ``indices`` (default all) new parameters: one set for all, or one per index."""
        idx = self._indices(indices)
        items = [robots] * idx.size if isinstance(robots, RobotParams) else list(robots)
        if len(items) != idx.size:
            raise ValueError(f"robots must be one RobotParams or {idx.size} of them, got {len(items)}")
        for i, robot in zip(idx, items, strict=True):
            if not isinstance(robot, RobotParams):
                raise ValueError(f"robots[{i}] must be a RobotParams, got {type(robot).__name__}")
            self._params[i] = pack_params(robot, self.config)
            self._robots[i] = robot

    def set_odometry_scale(self, scale: ArrayLike, indices: ArrayLike | None = None) -> None:
        """Odometry's belief of each wheel's travel per count, relative to the truth (``(n, 4)``).

        1.0 (the default) is a perfectly known wheel radius; 1.01 makes odometry count that wheel's
        travel 1 % long. A systematic odometry error, as a wrongly measured wheel radius gives.
        """
        idx = self._indices(indices)
        arr = np.broadcast_to(np.asarray(scale, dtype=np.float64), (idx.size, 4))
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0.5) or np.any(arr >= 1.5):
            raise ValueError("odometry scale must lie in (0.5, 1.5) for every wheel")
        for w in range(4):
            self._params[idx, layout.WHEEL_PARAMS + w * layout.WHEEL_PARAM_SIZE + layout.ODOMETRY_SCALE] = arr[:, w]

    def reset(
        self, poses: ArrayLike | None = None, indices: ArrayLike | None = None, deflections: ArrayLike | None = None
    ) -> None:
        """Put robots ``indices`` (default all) at rest at ``poses`` ``(n, 3)`` = ``(x [m], y [m], phi [rad])``.

        The wheel loops are at rest, and odometry starts at the true pose (the robot is told where
        it starts). ``deflections`` ``(n, 2)`` = ``(delta_f, delta_r)`` [rad] bends the frame at the
        start (default straight); the set-point generator then starts from that bend. Default
        pose: the origin, heading 0.
        """
        idx = self._indices(indices)
        pose = self._rows("poses", poses, idx.size, 3)
        bend = self._rows("deflections", deflections, idx.size, 2)
        stops = self._params[idx, layout.DEFLECTION_STOP][:, None]
        if np.any(np.abs(bend) > stops):
            raise ValueError("deflections must lie within +/- FrameParams.deflection_stop rad")
        self._state[idx] = 0.0
        self._state[idx, layout.X : layout.PHI + 1] = pose
        self._state[idx, layout.ODO_X : layout.ODO_PHI + 1] = pose
        self._state[idx, layout.DELTA_F : layout.DELTA_R + 1] = bend
        self._state[idx, layout.ODO_DELTA_F : layout.ODO_DELTA_R + 1] = bend
        self._state[idx, layout.PSI_REF] = 0.5 * (bend[:, 0] - bend[:, 1])
        self._state[idx, layout.S_SHAPE_SLOW] = 0.5 * (bend[:, 0] + bend[:, 1])
        self._commands[idx] = 0.0

    @staticmethod
    def _rows(name: str, value: ArrayLike | None, rows: int, columns: int) -> FloatArray:
        arr = np.zeros((rows, columns)) if value is None else np.asarray(value, dtype=np.float64)
        if arr.shape != (rows, columns):
            raise ValueError(f"{name} must have shape ({rows}, {columns}), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
        return arr

    def _indices(self, indices: ArrayLike | None) -> IntArray:
        if indices is None:
            return np.arange(self.num_robots)
        idx = np.atleast_1d(np.asarray(indices))
        if idx.dtype == bool:
            if idx.shape != (self.num_robots,):
                raise ValueError(f"a boolean index must have shape ({self.num_robots},), got {idx.shape}")
            return np.flatnonzero(idx)
        if not np.issubdtype(idx.dtype, np.integer) or idx.ndim != 1:
            raise ValueError("indices must be a 1-D array of robot indices or a boolean mask")
        if idx.size and (idx.min() < 0 or idx.max() >= self.num_robots):
            raise ValueError(f"indices must lie in [0, {self.num_robots - 1}], got {idx.tolist()}")
        return idx.astype(np.intp)

    # ---------------------------------------------------------------- commands
    def command_motion(self, u: ArrayLike, c: ArrayLike) -> None:
        """Command speed ``u`` [m/s] and equivalent curvature ``c`` [1/m] for every robot, shape ``(N,)``.

        The set-point generator turns them into four wheel speeds by (18)-(21), steering the
        deflection towards ``psi(c)`` at most at ``config.deflection_rate_limit``.
        Ranges: ``|u| <= RobotParams.max_speed``, ``|c| <= c_max``.
        """
        u_arr = self._as_batch("u", u)
        c_arr = self._as_batch("c", c)
        commands = np.zeros((self.num_robots, 4))
        commands[:, 0] = u_arr
        commands[:, 1] = c_arr
        self._check(layout.MODE_MOTION, commands, ("u [m/s]", "c [1/m]"), (layout.MAX_SPEED, layout.C_MAX))
        self._commands = commands
        self._mode = layout.MODE_MOTION

    def command_wheels(self, wheel_speeds: ArrayLike) -> None:
        """Command four wheel-speed set-points [rad/s] per robot, shape ``(N, 4)`` ordered LF, RF, LR, RR.

        The frame then bends as the axles turn, not necessarily in pure bending. Range:
        ``|w| <= RobotParams.max_wheel_speed``.
        """
        arr = np.asarray(wheel_speeds, dtype=np.float64)
        if arr.shape != (self.num_robots, 4):
            raise ValueError(f"wheel_speeds must have shape ({self.num_robots}, 4), got {arr.shape}")
        commands = np.ascontiguousarray(arr)
        names = tuple(f"wheel speed {n} [rad/s]" for n in WHEEL_NAMES)
        self._check(layout.MODE_WHEELS, commands, names, (layout.MAX_WHEEL_SPEED,) * 4)
        self._commands = commands
        self._mode = layout.MODE_WHEELS

    def _as_batch(self, name: str, value: ArrayLike) -> FloatArray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape == () and self.num_robots == 1:
            arr = arr.reshape(1)
        if arr.shape != (self.num_robots,):
            raise ValueError(f"{name} must have shape ({self.num_robots},), got {arr.shape}")
        return arr

    def _check(self, mode: int, commands: FloatArray, names: tuple[str, ...], limits: tuple[int, ...]) -> None:
        robot, column = kernels.first_invalid_command(mode, commands, self._params)
        if robot >= 0:
            bound = self._params[robot, limits[column]]
            raise ValueError(
                f"{names[column]} of robot {robot} must be finite and within [-{bound:.6g}, {bound:.6g}], "
                f"got {float(commands[robot, column])!r}"
            )

    def advance(self, ticks: int = 1) -> None:
        """Run every robot ``ticks`` physics ticks (``ticks * dt`` seconds) under the last command."""
        if isinstance(ticks, bool) or not isinstance(ticks, int | np.integer) or ticks < 0:
            raise ValueError(f"ticks must be an integer >= 0, got {ticks!r}")
        if self._threads > 1:
            set_num_threads(self._threads)
        bad = self._advance(
            self._state, self._params, self._mode, self._commands, int(ticks),
            self.config.wheel_dynamics, self.config.encoder_quantisation,
        )  # fmt: skip
        if bad:
            rows = np.flatnonzero(~np.all(np.isfinite(self._state), axis=1))
            raise FloatingPointError(f"simulator state became non-finite for robot(s) {rows.tolist()}")

    # ---------------------------------------------------------------- readings
    def _columns(self, start: int, count: int) -> FloatArray:
        return self._state[:, start : start + count].copy()

    def row_readings(self, index: int, names: tuple[str, ...]) -> dict[str, Any]:
        """Robot ``index``'s readings ``names``, each equal to ``getattr(self, name)[index]``.

        Scalars come as ``np.float64``, vectors as fresh arrays. This reads one row instead of
        copying every robot's columns first: the single env builds its info from it each step.
        Only the readings of :data:`ROW_READINGS` are offered.
        """
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < self.num_robots:
            raise IndexError(f"index must be an integer in [0, {self.num_robots}), got {index!r}")
        row = self._state[index]
        readings: dict[str, Any] = {}
        for name in names:
            if name not in ROW_READINGS:
                raise ValueError(f"no reading {name!r}: row_readings offers {', '.join(ROW_READINGS)}")
            if name == "wheel_slip_velocity":
                along = row[layout.SLIP_ALONG : layout.SLIP_ALONG + 4]
                readings[name] = np.hypot(along, row[layout.SLIP_ACROSS : layout.SLIP_ACROSS + 4])
                continue
            start, count = ROW_READINGS[name]
            readings[name] = row[start] if count == 0 else row[start : start + count].copy()
        return readings

    @property
    def time(self) -> FloatArray:
        """Simulated time since reset [s], ``(N,)``."""
        return self._columns(layout.TIME, 1)[:, 0]

    @property
    def true_pose(self) -> FloatArray:
        """True pose of the equivalent centre O: ``(N, 3)`` = (x [m], y [m], phi [rad], unwrapped)."""
        return self._columns(layout.X, 3)

    @property
    def deflection(self) -> FloatArray:
        """True axle deflections relative to the chord, ``(N, 2)`` = (delta_f, delta_r) [rad]."""
        return self._columns(layout.DELTA_F, 2)

    @property
    def true_speed(self) -> FloatArray:
        """True speed of O along the chord, ``(N,)`` [m/s]: ``(u_f cos delta_f + u_r cos delta_r) / 2``."""
        return self._columns(layout.TRUE_SPEED, 1)[:, 0]

    @property
    def odometry_pose(self) -> FloatArray:
        """Pose of O integrated from encoder counts alone, ``(N, 3)`` [m, m, rad]."""
        return self._columns(layout.ODO_X, 3)

    @property
    def odometry_deflection(self) -> FloatArray:
        """Deflections estimated from encoder counts, ``(N, 2)`` [rad]."""
        return self._columns(layout.ODO_DELTA_F, 2)

    @property
    def measured_speed(self) -> FloatArray:
        """Speed of O the robot measures from its sensed wheel speeds, ``(N,)`` [m/s]."""
        return self._columns(layout.MEASURED_U, 1)[:, 0]

    @property
    def measured_curvature(self) -> FloatArray:
        """Equivalent curvature (16) of the odometry bend, ``(N,)`` [1/m]."""
        return self._columns(layout.MEASURED_C, 1)[:, 0]

    @property
    def wheel_speeds(self) -> FloatArray:
        """True wheel speeds, ``(N, 4)`` [rad/s]."""
        return self._columns(layout.WHEEL_SPEED, 4)

    @property
    def sensed_wheel_speeds(self) -> FloatArray:
        """Wheel speeds from the filtered, differentiated encoders, ``(N, 4)`` [rad/s]."""
        return self._columns(layout.SENSED_SPEED, 4)

    @property
    def wheel_setpoints(self) -> FloatArray:
        """Wheel-speed set-points of the last tick, ``(N, 4)`` [rad/s]."""
        return self._columns(layout.SETPOINT, 4)

    @property
    def wheel_angles(self) -> FloatArray:
        """True wheel angles, ``(N, 4)`` [rad]."""
        return self._columns(layout.WHEEL_ANGLE, 4)

    @property
    def encoder_counts(self) -> NDArray[np.int64]:
        """Encoder counts, ``(N, 4)``."""
        return self._columns(layout.ENCODER_COUNT, 4).astype(np.int64)

    @property
    def wheel_voltages(self) -> FloatArray:
        """Motor voltages of the last tick, ``(N, 4)`` [V] (0 with ideal wheels)."""
        return self._columns(layout.VOLTAGE, 4)

    @property
    def traction_usage(self) -> FloatArray:
        """Peak traction demand over the last advance per wheel / (mu N), ``(N, 4)`` (dimensionless).

        The demand is the ground force rolling would need (inertia plus beam end loads (9), (10));
        1.0 = at the friction limit. Above 1 the wheel slides (``contact="friction"``) and the
        ground gives only mu N; under ``contact="rolling"`` the wheel rolls anyway.
        """
        return self._columns(layout.PEAK_TRACTION, 4)

    @property
    def wheel_slip_velocity(self) -> FloatArray:
        """Speed of each wheel's contact sliding over the ground in the last tick, ``(N, 4)`` [m/s].

        ``|sigma|`` with ``sigma`` = (along the wheel, across it) of the contact's velocity minus the
        wheel surface's; 0 while the wheel rolls and always 0 under ``SimConfig(contact="rolling")``.
        """
        along = self._state[:, layout.SLIP_ALONG : layout.SLIP_ALONG + 4]
        across = self._state[:, layout.SLIP_ACROSS : layout.SLIP_ACROSS + 4]
        return np.hypot(along, across)

    @property
    def wheel_slip_velocity_components(self) -> FloatArray:
        """Slip velocity of each contact, ``(N, 4, 2)`` = (along the wheel, across it, left positive) [m/s]."""
        along = self._state[:, layout.SLIP_ALONG : layout.SLIP_ALONG + 4]
        across = self._state[:, layout.SLIP_ACROSS : layout.SLIP_ACROSS + 4]
        return np.stack([along, across], axis=-1)

    @property
    def wheel_slip_distance(self) -> FloatArray:
        """Distance each wheel's contact has slid over the ground since reset, ``(N, 4)`` [m]."""
        return self._columns(layout.WHEEL_SLIP_DISTANCE, 4)

    @property
    def odometry_error(self) -> FloatArray:
        """``|odometry position - true position|`` of O, ``(N,)`` [m]."""
        return np.hypot(
            self._state[:, layout.ODO_X] - self._state[:, layout.X],
            self._state[:, layout.ODO_Y] - self._state[:, layout.Y],
        )

    @property
    def chord_mismatch_rate(self) -> FloatArray:
        """The kinematic frame's along-chord mismatch in the last tick, ``(N,)`` [m/s].

        ``t . (v_Pf - v_Pr) - d'``: how fast the axle midpoints' motion along the chord differs from
        the change of the strip's chord. The kinematic frame drops it each tick with no force and
        no effect on odometry; it is not contact sliding (see :attr:`slip_distance`).
        """
        return self._columns(layout.CHORD_MISMATCH_RATE, 1)[:, 0]

    @property
    def chord_mismatch_distance(self) -> FloatArray:
        """Accumulated ``|chord_mismatch_rate| dt`` plus motion lost at the deflection stop, ``(N,)`` [m]."""
        return self._columns(layout.CHORD_MISMATCH_DISTANCE, 1)[:, 0]

    @property
    def slip_distance(self) -> FloatArray:
        """Contact sliding since reset, ``(N,)`` [m]: the mean of :attr:`wheel_slip_distance` over the wheels.

        Only what the contacts slid over the ground under the friction limit; 0 under
        ``SimConfig(contact="rolling")``. The kinematic mismatch is :attr:`chord_mismatch_distance`.
        """
        return self._columns(layout.SLIP_DISTANCE, 1)[:, 0]

    @property
    def energy(self) -> dict[str, FloatArray]:
        """Energy bookkeeping since reset, each ``(N,)`` [J].

        * ``motor_work``: the motor torques' work, sum over the wheels of ``K V dTheta``;
        * ``damping_loss``: back-EMF and viscous loss, sum of ``C omega^2 dt``;
        * ``friction_loss``: work of friction at the sliding contacts (``mu N |sigma| dt``);
        * ``strain_energy``: the strip's bending energy now, ``(2 EI / l)(psi_f^2 - psi_f psi_r + psi_r^2)``
          (whose derivatives are the end moments (9), (10));
        * ``kinetic_energy``: the wheels' ``J_w omega^2 / 2`` and each contact's quarter mass
          ``m_q |v|^2 / 2`` now.

        From rest, ``motor_work = strain_energy + kinetic_energy + damping_loss + friction_loss``
        up to the integration error (tests/sim/test_energy.py).
        """
        s, p = self._state, self._params
        psi_f, psi_r = s[:, layout.DELTA_F], -s[:, layout.DELTA_R]
        strain = 2.0 * p[:, layout.STIFFNESS] / p[:, layout.LENGTH] * (psi_f**2 - psi_f * psi_r + psi_r**2)
        r = p[:, layout.WHEEL_RADIUS][:, None]
        omega = s[:, layout.WHEEL_SPEED : layout.WHEEL_SPEED + 4]
        along = r * omega + s[:, layout.SLIP_ALONG : layout.SLIP_ALONG + 4]
        across = s[:, layout.SLIP_ACROSS : layout.SLIP_ACROSS + 4]
        inertia = np.array([robot.wheels.wheel_inertia for robot in self._robots])
        kinetic = 0.5 * inertia * np.sum(omega**2, axis=1) + 0.5 * p[:, layout.QUARTER_MASS] * np.sum(
            along**2 + across**2, axis=1
        )
        return {
            "motor_work": s[:, layout.MOTOR_WORK].copy(),
            "damping_loss": s[:, layout.DAMPING_LOSS].copy(),
            "friction_loss": s[:, layout.FRICTION_LOSS].copy(),
            "strain_energy": strain,
            "kinetic_energy": kinetic,
        }

    @property
    def distance_travelled(self) -> FloatArray:
        """Path length of O since reset, ``(N,)`` [m]."""
        return self._columns(layout.DISTANCE, 1)[:, 0]

    def state_view(self) -> FloatArray:
        """The state rows, read-only and without a copy, for compiled code.

        Compiled code reads a row only through :mod:`cfr_gym.sim.readers` (the envs' task
        kernels do); the columns themselves are the simulator's own business.
        """
        view = self._state.view()
        view.setflags(write=False)
        return view

    def state_array(self) -> FloatArray:
        """A copy of the raw state rows, for checkpoints and tests."""
        return self._state.copy()
