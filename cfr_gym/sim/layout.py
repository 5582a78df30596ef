"""Column layout of the simulator's batch arrays.

The simulator keeps all robots in two float64 arrays, one row per robot, so that one compiled
loop serves one robot and a thousand alike and each robot's data sits in one cache-friendly row:

* ``state[N, STATE_SIZE]``: everything that evolves;
* ``params[N, PARAM_SIZE]``: each robot's constants, including its exactly discretised wheel loops.

Module-level integers are compile-time constants to numba. Only code inside ``cfr_gym.sim``
reads these columns; everything above the simulator reads the state through
:mod:`cfr_gym.sim.readers` (compiled code) or :class:`~cfr_gym.sim.CFRSimulator`'s properties.
Compiled code freezes these constants when it is compiled and numba's on-disk cache does not see
a change here, so :func:`cfr_gym.sim.readers.source_fingerprint` always hashes this file and every
module with cached kernels checks that hash at import (:func:`cfr_gym.sim.readers.discard_stale_kernels`).
"""

from __future__ import annotations

# --- state: true pose of O and deflections [m, m, rad, rad, rad]
X, Y, PHI, DELTA_F, DELTA_R = 0, 1, 2, 3, 4
# --- odometry estimate of the same five, integrated from encoder counts alone
ODO_X, ODO_Y, ODO_PHI, ODO_DELTA_F, ODO_DELTA_R = 5, 6, 7, 8, 9
# --- per wheel (LF, RF, LR, RR), each a block of 4 columns
WHEEL_ANGLE = 10  # true wheel angle Theta [rad]
WHEEL_SPEED = 14  # true wheel speed [rad/s]
ENCODER_COUNT = 18  # encoder count (an integer held in a float) [counts]
FILTER_STATE_A = 22  # encoder-filter state 1 per wheel
FILTER_STATE_B = 26  # encoder-filter state 2 per wheel
PI_INTEGRAL = 30  # integral of the speed error [rad]
VOLTAGE = 34  # motor voltage of the last tick [V]
SENSED_SPEED = 38  # filtered, differentiated encoder speed [rad/s]
SETPOINT = 42  # wheel-speed set-point of the last tick [rad/s]
PEAK_TRACTION = 46  # largest traction usage during the last advance (1.0 = at mu N)
# --- scalars
PSI_REF = 50  # deflection the set-point generator is steering towards now [rad]
CHORD_MISMATCH_RATE = 51  # the axles' along-chord mismatch t . (v_Pf - v_Pr) - d', last tick [m/s]
SLIP_DISTANCE = 52  # accumulated contact sliding [m]: the mean over the four wheels of their slide
MEASURED_U = 53  # speed of O from sensed wheel speeds [m/s]
MEASURED_C = 54  # curvature from the odometry deflection (16) [1/m]
TIME = 55  # simulated time [s]
DISTANCE = 56  # distance travelled by O [m]
# --- contact (physics v2), per wheel blocks of 4 (LF, RF, LR, RR); zero under contact="rolling"
SLIP_ALONG = 57  # slip velocity of the contact along the wheel, body minus wheel surface [m/s]
SLIP_ACROSS = 61  # slip velocity of the contact across the wheel (left positive) [m/s]
WHEEL_SLIP_DISTANCE = 65  # accumulated |slip velocity| of each contact [m]
TRUE_SPEED = 69  # true speed of O along the chord at the end of the last advance [m/s]
# --- bookkeeping (physics v3): kinematic mismatch and energy, accumulated since reset
CHORD_MISMATCH_DISTANCE = 70  # |along-chord mismatch| dt plus motion lost at the deflection stop [m]
MOTOR_WORK = 71  # sum over the wheels of K V dTheta: work the motor torques K V did [J]
DAMPING_LOSS = 72  # sum over the wheels of C omega^2 dt: back-EMF and viscous loss [J]
FRICTION_LOSS = 73  # sum over the wheels of the sliding contacts' friction work [J]
S_SHAPE_SLOW = 74  # the set-point generator's estimate of the S-shape, odometry's over 1 s [rad]
STATE_SIZE = 75

# --- params: frame
LENGTH, HALF_TRACK, WHEEL_RADIUS, STIFFNESS = 0, 1, 2, 3
PSI_MAX, DEFLECTION_STOP, QUARTER_MASS, TRACTION_LIMIT = 4, 5, 6, 7
C_MAX, MAX_WHEEL_SPEED, MAX_SPEED, ENCODER_STEP = 8, 9, 10, 11
SUPPLY_VOLTAGE, PSI_RATE_LIMIT, DT, BEND_GAIN = 12, 13, 14, 15
# --- params: per wheel block of WHEEL_PARAM_SIZE starting at WHEEL_PARAMS + w * WHEEL_PARAM_SIZE
WHEEL_PARAMS = 16
P_ANGLE_FROM_SPEED, P_SPEED_DECAY, P_ANGLE_FROM_VOLT, P_SPEED_FROM_VOLT = 0, 1, 2, 3
F_A00, F_A01, F_A10, F_A11, F_B0, F_B1, F_C0, F_C1 = 4, 5, 6, 7, 8, 9, 10, 11
K_PROPORTIONAL, K_INTEGRAL, ODOMETRY_SCALE = 12, 13, 14
# the rolling plant's response to a load torque [N m] held over the tick (physics v3)
P_ANGLE_FROM_LOAD, P_SPEED_FROM_LOAD = 15, 16
# the wheel alone (inertia J_w, no body mass), while its contact slides: speed, voltage, torque inputs
S_ANGLE_FROM_SPEED, S_SPEED_DECAY, S_ANGLE_FROM_VOLT, S_SPEED_FROM_VOLT = 17, 18, 19, 20
S_ANGLE_FROM_TORQUE, S_SPEED_FROM_TORQUE = 21, 22
# the motor constants, for the energy bookkeeping: K [N m/V] and C [N m s/rad]
TORQUE_PER_VOLT, DAMPING = 23, 24
WHEEL_PARAM_SIZE = 25
# --- params: contact (physics v2), after the wheel blocks
CONTACT_FRICTION = WHEEL_PARAMS + 4 * WHEEL_PARAM_SIZE  # 1.0: friction-circle contact; 0.0: rolling (v1)
CHORD_FEEDFORWARD = CONTACT_FRICTION + 1  # 1.0: set-points carry the chord's rate d'; 0.0: v1's (19)
BRAKE_TORQUE = CONTACT_FRICTION + 2  # [N m] each wheel's holding brake (physics v3); 0: no brake
PARAM_SIZE = CONTACT_FRICTION + 3

# command modes
MODE_MOTION = 0  # (u, c) commands through the pure-bending set-point generator (16)-(21)
MODE_WHEELS = 1  # four wheel-speed set-points
