"""Compiled 1 kHz inner loop: four wheel loops, the two-axle frame, odometry, traction.

One function, :func:`_advance_robot`, advances one robot (one row of the batch arrays) by a
number of ticks. Two drivers call it: a serial loop (small batches, no thread start-up cost) and
a ``prange`` loop over robots (large batches). Both run the same code, so a batch of N robots
equals N single runs bit for bit. Everything is compiled with ``cache=True``, so a new process
loads the machine code from disk instead of recompiling.

Frame kinematics (docs/model.md, "The frame"). Each axle is a differential drive whose midpoint moves along
its own heading: ``u_f = r_w (w_fl + w_fr) / 2`` and ``phi_f' = r_w (w_fr - w_fl) / (2 a)``
(the inverse of (21)), likewise the rear. With the axle midpoints at ``O +/- (d/2) t``:

.. math::
    O' = \\tfrac12 (v_{Pf} + v_{Pr}), \\quad
    \\phi' = \\frac{n \\cdot (v_{Pf} - v_{Pr})}{d}
           = \\frac{u_f \\sin\\delta_f - u_r \\sin\\delta_r}{d}, \\quad
    \\delta_f' = \\phi_f' - \\phi', \\quad \\delta_r' = \\phi_r' - \\phi'

In pure bending (``delta_f = -delta_r = psi``, wheels from (21)) this is exactly ``phi' = u c`` of
(14), (16).

Loads (physics v3). Each wheel's motor drives the loaded plant ``J_eff w' = K V - C w + r_w B_x``
(:mod:`cfr_gym.model.motor`): ``B_x`` is what the frame pushes the contact with along its wheel,
the couple of the axle's end moment (9), (10), the along-wheel part of the transverse force
``R = (m_f - m_r) / d`` and the strip's axial tension. Four driven wheels over-determine the
frame's three velocities by one, the chord's rate; the tension is the multiplier of that
constraint, solved each tick so that the axles' along-chord motion ends equal to ``d'`` (what is
left, the along-chord mismatch ``t . (v_Pf - v_Pr) - d'``, is bookkept as
``chord_mismatch_distance``, not as slip). A contact whose demand leaves the friction circle
slides: the wheel (``J_w``) and its quarter mass (``m_q``) then move apart under ``mu N``, solved
implicitly over the tick. The simulator keeps the energy books (``CFRSimulator.energy``).

Integration: the explicit midpoint rule for the deflections, the exact arc for the pose over each tick
(velocity constant in the chord frame while the chord turns at a constant rate), and sines and
cosines advanced by small-angle rotations, so the loop calls no transcendental function per tick.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numpy.typing import NDArray

from cfr_gym.sim import layout
from cfr_gym.sim.readers import discard_stale_kernels, source_fingerprint

FloatArray = NDArray[np.float64]


S_SHAPE_TIME = 1.0
"""[s] the time constant of the set-point generator's estimate of the S-shape (see ``_advance_robot``)."""


@nb.njit(inline="always", cache=True)
def _small_sincos(h: float) -> tuple[float, float]:
    """sin and cos of a small angle (|h| <= 0.02 rad, one tick's turn) by Taylor series.

    Truncation error below 5e-17 for |h| <= 0.02; one tick turns a wheel axle by at most about
    0.006 rad at full wheel speed.
    """
    h2 = h * h
    return h * (1.0 - h2 * (1.0 / 6.0) * (1.0 - h2 * 0.05)), 1.0 - h2 * 0.5 * (
        1.0 - h2 * (1.0 / 12.0) * (1.0 - h2 / 30.0)
    )


@nb.njit(inline="always", cache=True)
def _sinc(x: float) -> float:
    """sin(x)/x for |x| <= 1 by its Taylor series to x^16 (error below 3e-17).

    Estrin's scheme (pairs of terms evaluated independently) keeps the dependency chain short:
    this sits on the critical path of every tick.
    """
    z = x * x
    z2 = z * z
    z4 = z2 * z2
    low = (1.0 - z * (1.0 / 6.0)) + z2 * (1.0 / 120.0 - z * (1.0 / 5040.0))
    high = (1.0 / 362880.0 - z * (1.0 / 39916800.0)) + z2 * (1.0 / 6227020800.0 - z * (1.0 / 1307674368000.0))
    return low + z4 * (high + z4 * (1.0 / 355687428096000.0))


@nb.njit(inline="always", cache=True)
def _chord(delta_f: float, delta_r: float, length: float) -> float:
    """Chord length d [m] between the axle midpoints (see ``cfr_gym.model.kinematics.chord_length``)."""
    beta = 0.5 * (delta_f + delta_r)
    return length * _sinc(0.5 * (delta_f - delta_r)) / (1.0 + 0.1 * beta * beta)


@nb.njit(inline="always", cache=True)
def _rotate(s: float, c: float, h: float) -> tuple[float, float]:
    """(sin, cos) of angle + h from (sin, cos) of angle, for a small h."""
    sh, ch = _small_sincos(h)
    return s * ch + c * sh, c * ch - s * sh


@nb.njit(inline="always", cache=True)
def _limit_deflection(delta: float, s: float, c: float, stop: float) -> tuple[float, float, float, float]:
    """Hold a deflection at the mechanical stop; returns (delta, sin, cos, angle lost)."""
    if delta > stop:
        return stop, math.sin(stop), math.cos(stop), delta - stop
    if delta < -stop:
        return -stop, -math.sin(stop), math.cos(stop), -stop - delta
    return delta, s, c, 0.0


@nb.njit(inline="always", cache=True)
def _frame_tick(
    pose: tuple[float, float, float, float, float],
    defl: tuple[float, float, float, float, float, float, float],
    uf: float,
    ur: float,
    wf: float,
    wr: float,
    vf: float,
    vr: float,
    length: float,
    stop: float,
    dt: float,
) -> tuple[
    tuple[float, float, float, float, float],
    tuple[float, float, float, float, float, float, float],
    float,
    float,
    float,
]:
    """One tick of the two-axle frame kinematics.

    ``pose = (x, y, phi, sin phi, cos phi)``, ``defl = (delta_f, sin, cos, delta_r, sin, cos, d)``
    with ``d`` the chord length (carried, since it sits on the critical path);
    axle speeds ``uf, ur`` [m/s] along each axle's heading, the axle midpoints' sideways (left)
    slip speeds ``vf, vr`` [m/s] and axle heading rates ``wf, wr`` [rad/s] are held over the tick.
    Returns the new pose and deflections, the chord slip rate [m/s], the speed of O [m/s] and the
    deflection angle lost at the mechanical stop [rad].

    The deflections take an explicit midpoint step (second order); the pose takes the exact arc
    for the midpoint chord-frame velocity held while the chord turns at the midpoint rate. In
    steady pure bending both are exact.
    """
    x, y, phi, sphi, cphi = pose
    df, sdf, cdf, dr, sdr, cdr, d = defl
    # explicit midpoint: rates at the start, deflections half a tick on, rates there
    # v_P = u (cos delta, sin delta) + v (-sin delta, cos delta) in the chord frame
    turn0 = (uf * sdf + vf * cdf - ur * sdr - vr * cdr) / d
    half_f = 0.5 * dt * (wf - turn0)
    half_r = 0.5 * dt * (wr - turn0)
    sdf_m, cdf_m = _rotate(sdf, cdf, half_f)
    sdr_m, cdr_m = _rotate(sdr, cdr, half_r)
    nf = uf * sdf_m + vf * cdf_m  # n . v_Pf
    nr = ur * sdr_m + vr * cdr_m
    tf = uf * cdf_m - vf * sdf_m  # t . v_Pf
    tr = ur * cdr_m - vr * sdr_m
    phi_rate = (nf - nr) / _chord(df + half_f, dr + half_r, length)  # n . (v_Pf - v_Pr) / d
    v_t = 0.5 * (tf + tr)  # O' in the chord frame
    v_n = 0.5 * (nf + nr)
    along = tf - tr  # t . (v_Pf - v_Pr)
    # the pose: exact arc for the chord-frame velocity held while the chord turns by 2h
    h = 0.5 * dt * phi_rate
    sh, ch = _small_sincos(h)
    h2 = h * h
    arc = 1.0 - h2 * (1.0 / 6.0) * (1.0 - h2 * 0.05)  # sin(h)/h
    smid = sphi * ch + cphi * sh
    cmid = cphi * ch - sphi * sh
    x += dt * arc * (v_t * cmid - v_n * smid)
    y += dt * arc * (v_t * smid + v_n * cmid)
    s2h, c2h = 2.0 * sh * ch, ch * ch - sh * sh
    sphi, cphi = sphi * c2h + cphi * s2h, cphi * c2h - sphi * s2h
    phi += 2.0 * h
    step_f = dt * (wf - phi_rate)
    step_r = dt * (wr - phi_rate)
    sdf, cdf = _rotate(sdf, cdf, step_f)
    sdr, cdr = _rotate(sdr, cdr, step_r)
    df, sdf, cdf, lost_f = _limit_deflection(df + step_f, sdf, cdf, stop)
    dr, sdr, cdr, lost_r = _limit_deflection(dr + step_r, sdr, cdr, stop)
    d_new = _chord(df, dr, length)
    slip = along - (d_new - d) / dt
    speed = math.sqrt(v_t * v_t + v_n * v_n)
    return (x, y, phi, sphi, cphi), (df, sdf, cdf, dr, sdr, cdr, d_new), slip, speed, lost_f + lost_r


@nb.njit(cache=True)
def deflection_for_curvature(c: float, length: float) -> float:
    """``psi`` [rad] with ``psi / cos psi = c l / 2`` (18); Newton as in ``model.kinematics``."""
    y = abs(c) * 0.5 * length
    psi = min(y, 0.5 * math.pi)
    for _ in range(60):
        step = (psi - y * math.cos(psi)) / (1.0 + y * math.sin(psi))
        psi -= step
        if abs(step) <= 1e-15 * max(1.0, psi):
            break
    return psi if c >= 0.0 else -psi


@nb.njit(inline="always", cache=True)
def _chord_rate_factor(psi: float) -> float:
    """``(psi cos psi - sin psi) / psi^2``, so that ``d' = l psi' * factor`` in pure bending.

    ``d = l sin(psi)/psi``; near 0 the series ``-psi/3 + psi^3/30`` avoids the 0/0.
    """
    if abs(psi) < 1e-3:
        return psi * (-1.0 / 3.0 + psi * psi * (1.0 / 30.0))
    return (psi * math.cos(psi) - math.sin(psi)) / (psi * psi)


@nb.njit(inline="always", cache=True)
def _deadband(x: float, width: float) -> float:
    """``x`` moved towards 0 by ``width``, and 0 within ``width`` of 0 (continuous)."""
    if x > width:
        return x - width
    if x < -width:
        return x + width
    return 0.0


@nb.njit(inline="always", cache=True)
def _strip_tension(
    defl: tuple[float, float, float, float, float, float, float],
    dtheta: tuple[float, float, float, float],
    sx: tuple[float, float, float, float],
    sy: tuple[float, float, float, float],
    braked: tuple[bool, bool, bool, bool],
    roll_compliance: tuple[float, float, float, float],
    slide_compliance: float,
    r: float,
    a: float,
    length: float,
    inv_dt: float,
    grip: float,
) -> tuple[float, float, float, float, float, float]:
    """The strip's axial tension this tick, as forces on the four contacts.

    Returns the along-wheel force [N] on LF, RF, LR, RR (forward positive) and the across-wheel
    force [N] on each front and each rear contact (left positive), from the tension ``T`` [N]
    that makes ``t . (v_Pf - v_Pr) = d'`` at the end of the tick. ``T`` pulls the front axle back
    along the chord (``-T t``) and the rear one forward; in an axle's own frame the chord lies at
    ``-delta``, so each of its wheels takes ``-/+ T cos(delta) / 2`` along and ``+/- T sin(delta) / 2``
    across. Each contact's velocity along its wheel answers a force on it with a compliance over
    the tick: ``roll_compliance`` (``r_w^2`` times the loaded plant's speed per unit torque) while
    it rolls, ``slide_compliance`` (``dt / m_q``, the quarter mass alone) while it slides, none
    while its brake holds it (four held wheels: no motion, no tension).

    ``dtheta`` are the wheel turns this tick without ``T`` [rad], ``sx, sy`` the contacts' slip
    velocities [m/s]; ``d'`` is the chord's rate from the deflection rates those turns give;
    ``grip`` [N] caps ``|T|`` (four times ``mu N``). The per-wheel inputs are tuples of scalars,
    not arrays: each array passed into this inlined function cost an (atomic) reference-count
    increment and decrement per tick, about a tenth of the kernel's time.
    """
    df, sdf, cdf, dr, sdr, cdr, d = defl
    v0 = r * dtheta[0] * inv_dt + sx[0]
    v1 = r * dtheta[1] * inv_dt + sx[1]
    v2 = r * dtheta[2] * inv_dt + sx[2]
    v3 = r * dtheta[3] * inv_dt + sx[3]
    uf, ur = 0.5 * (v0 + v1), 0.5 * (v2 + v3)
    side_f, side_r = 0.5 * (sy[0] + sy[1]), 0.5 * (sy[2] + sy[3])
    wf, wr = (v1 - v0) / (2.0 * a), (v3 - v2) / (2.0 * a)
    along = (uf * cdf - side_f * sdf) - (ur * cdr - side_r * sdr)
    phi_rate = ((uf * sdf + side_f * cdf) - (ur * sdr + side_r * cdr)) / d
    # d = l sinc(psi_m) / (1 + beta^2 / 10): psi_m' = (w_f - w_r)/2, beta' = (w_f + w_r)/2 - phi'
    psi_m, beta = 0.5 * (df - dr), 0.5 * (df + dr)
    den = 1.0 + 0.1 * beta * beta
    d_rate = length * (
        _chord_rate_factor(psi_m) * 0.5 * (wf - wr) / den
        - _sinc(psi_m) * 0.2 * beta / (den * den) * (0.5 * (wf + wr) - phi_rate)
    )
    mismatch = along - d_rate
    compliance = 0.0
    for w in range(4):
        sliding = sx[w] != 0.0 or sy[w] != 0.0
        if sliding:
            c = slide_compliance
        elif braked[w]:
            c = 0.0
        else:
            c = roll_compliance[w]
        compliance += c * (cdf * cdf if w < 2 else cdr * cdr)
    if compliance == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # the four contacts cannot hold more tension than their grip: beyond it (reached where a
    # deflection sits at the mechanical stop, whose motion the chord's rate cannot follow) the
    # tension is capped, and what it cannot remove stays a mismatch
    tension = min(max(4.0 * mismatch / compliance, -grip), grip)
    front, rear = -0.5 * tension * cdf, 0.5 * tension * cdr
    return front, front, rear, rear, 0.5 * tension * sdf, -0.5 * tension * sdr


@nb.njit(cache=True)
def _advance_robot(
    s: FloatArray,
    p: FloatArray,
    mode: int,
    command: FloatArray,
    ticks: int,
    wheel_dynamics: bool,
    quantise: bool,
) -> bool:
    """Advance one robot (state row ``s``, parameter row ``p``) by ``ticks``; False if non-finite.

    The hot loop works on local copies of the row (no aliasing between state and parameters),
    written back once at the end.
    """
    length, a, r = p[layout.LENGTH], p[layout.HALF_TRACK], p[layout.WHEEL_RADIUS]
    dt, step, vsat, stop = p[layout.DT], p[layout.ENCODER_STEP], p[layout.SUPPLY_VOLTAGE], p[layout.DEFLECTION_STOP]
    inv_step = 1.0 / step
    inv_dt = 1.0 / dt
    ei2_l = 2.0 * p[layout.STIFFNESS] / length
    inv_two_a = 1.0 / (2.0 * a)
    qm = p[layout.QUARTER_MASS]
    qmr = qm * r
    bend_gain = p[layout.BEND_GAIN]
    # one count of one wheel turns its axle by this much; no deadband for an ideal encoder
    bend_deadband = r * step * inv_two_a if (quantise and wheel_dynamics) else 0.0
    friction = p[layout.CONTACT_FRICTION] != 0.0
    limit = p[layout.TRACTION_LIMIT]
    limit2 = limit * limit
    inv_qm = 1.0 / qm
    brake = p[layout.BRAKE_TORQUE]  # [N m]
    park_speed = 10.0 * step  # [rad/s] one count per 0.1 s

    # per-wheel constants and states as local arrays
    wp = np.empty((4, layout.WHEEL_PARAM_SIZE))
    for w in range(4):
        for k in range(layout.WHEEL_PARAM_SIZE):
            wp[w, k] = p[layout.WHEEL_PARAMS + w * layout.WHEEL_PARAM_SIZE + k]
    # the strip tension's compliances (see _strip_tension): a rolling contact's, a sliding one's
    roll_compliance = (
        r * r * wp[0, layout.P_SPEED_FROM_LOAD], r * r * wp[1, layout.P_SPEED_FROM_LOAD],
        r * r * wp[2, layout.P_SPEED_FROM_LOAD], r * r * wp[3, layout.P_SPEED_FROM_LOAD],
    )  # fmt: skip
    slide_compliance = dt / qm
    grip = 4.0 * limit
    braked = np.zeros(4, dtype=np.bool_)
    # the per-wheel working arrays are rows of one allocation: an allocation each cost a tenth or
    # more of the kernel's time at 50 ticks a call
    scratch = np.empty((22, 4))
    theta = scratch[0]
    omega = scratch[1]
    count = scratch[2]
    xa = scratch[3]
    xb = scratch[4]
    xi = scratch[5]
    sensed = scratch[6]
    setpoint = scratch[7]
    dtheta = scratch[8]
    omega_new = scratch[9]
    odo_rate = scratch[10]
    load = scratch[11]
    dtheta_roll = scratch[12]
    omega_roll = scratch[13]
    fx = scratch[14]
    fy = scratch[15]
    sx = scratch[16]
    sy = scratch[17]
    wslip = scratch[18]
    vx = scratch[19]
    volt = scratch[20]
    peak = scratch[21]
    volt[:] = 0.0
    peak[:] = 0.0
    for w in range(4):
        theta[w] = s[layout.WHEEL_ANGLE + w]
        omega[w] = s[layout.WHEEL_SPEED + w]
        count[w] = s[layout.ENCODER_COUNT + w]
        xa[w] = s[layout.FILTER_STATE_A + w]
        xb[w] = s[layout.FILTER_STATE_B + w]
        xi[w] = s[layout.PI_INTEGRAL + w]
        sensed[w] = s[layout.SENSED_SPEED + w]
        setpoint[w] = s[layout.SETPOINT + w]
        sx[w] = s[layout.SLIP_ALONG + w]
        sy[w] = s[layout.SLIP_ACROSS + w]
        wslip[w] = s[layout.WHEEL_SLIP_DISTANCE + w]

    pose = (s[layout.X], s[layout.Y], s[layout.PHI], math.sin(s[layout.PHI]), math.cos(s[layout.PHI]))
    defl = (
        s[layout.DELTA_F], math.sin(s[layout.DELTA_F]), math.cos(s[layout.DELTA_F]),
        s[layout.DELTA_R], math.sin(s[layout.DELTA_R]), math.cos(s[layout.DELTA_R]),
        _chord(s[layout.DELTA_F], s[layout.DELTA_R], length),
    )  # fmt: skip
    odo = (
        s[layout.ODO_X],
        s[layout.ODO_Y],
        s[layout.ODO_PHI],
        math.sin(s[layout.ODO_PHI]),
        math.cos(s[layout.ODO_PHI]),
    )
    odo_defl = (
        s[layout.ODO_DELTA_F], math.sin(s[layout.ODO_DELTA_F]), math.cos(s[layout.ODO_DELTA_F]),
        s[layout.ODO_DELTA_R], math.sin(s[layout.ODO_DELTA_R]), math.cos(s[layout.ODO_DELTA_R]),
        _chord(s[layout.ODO_DELTA_F], s[layout.ODO_DELTA_R], length),
    )  # fmt: skip

    # set-point generator (16)-(21): psi_ref moves towards psi_cmd at the deflection rate limit
    u_cmd = command[0]
    psi_ref = s[layout.PSI_REF]
    psi_cmd = deflection_for_curvature(command[1], length) if mode == layout.MODE_MOTION else psi_ref
    cos_ref = math.cos(psi_ref)
    sin_ref = math.sin(psi_ref)
    c_ref = 2.0 * psi_ref / (length * cos_ref)
    chord_gain = 0.5 * length if p[layout.CHORD_FEEDFORWARD] != 0.0 else 0.0
    chord_factor = _chord_rate_factor(psi_ref)
    max_dpsi = p[layout.PSI_RATE_LIMIT] * dt

    s_slow = s[layout.S_SHAPE_SLOW]
    s_gain = dt / S_SHAPE_TIME
    slip_distance = s[layout.SLIP_DISTANCE]
    distance = s[layout.DISTANCE]
    mismatch = s[layout.CHORD_MISMATCH_RATE]
    mismatch_distance = s[layout.CHORD_MISMATCH_DISTANCE]
    motor_work = s[layout.MOTOR_WORK]
    damping_loss = s[layout.DAMPING_LOSS]
    friction_loss = s[layout.FRICTION_LOSS]

    for _ in range(ticks):
        if mode == layout.MODE_MOTION:
            dpsi = min(max(psi_cmd - psi_ref, -max_dpsi), max_dpsi)
            if dpsi != 0.0:
                psi_ref += dpsi
                cos_ref = math.cos(psi_ref)
                sin_ref = math.sin(psi_ref)
                c_ref = 2.0 * psi_ref / (length * cos_ref)
                chord_factor = _chord_rate_factor(psi_ref)
            # bend feedback from the odometry deflections: hold pure bending at psi_ref, with a
            # deadband of one count's deflection, so that quantised deflections cannot toggle the
            # counts of a parked robot
            bend_error = _deadband(psi_ref - 0.5 * (odo_defl[0] - odo_defl[3]), bend_deadband)
            s_shape = _deadband(0.5 * (odo_defl[0] + odo_defl[3]), bend_deadband)
            psi_rate = dpsi * inv_dt + bend_gain * bend_error
            turn = u_cmd * c_ref - bend_gain * s_shape  # (14)
            # (19) with the chord feedforward: the axle midpoints close in at d' while the frame bends,
            # and each axle's speed is over the cosine of its own deflection, psi_ref +- the S-shape
            # as odometry sees it over the last second (cos(psi +- S) ~ cos psi -+ S sin psi), so
            # that the two axles' motion along the chord fits the strip off pure bending too: with
            # both at cos psi_ref a steady S-bend's mismatch winds the four PI loops up against the
            # strip's tension (a c_max circle at 0.3 m/s then slides after about 5 minutes); the raw
            # odometry S (no filter) let the S-bend drift away from odometry's over an hour
            half_chord_rate = chord_gain * psi_rate * chord_factor
            if chord_gain != 0.0:
                s_slow += s_gain * (0.5 * (odo_defl[0] + odo_defl[3]) - s_slow)
                tilt = s_slow * sin_ref
                speed_f = (u_cmd + half_chord_rate) / (cos_ref - tilt)
                speed_r = (u_cmd - half_chord_rate) / (cos_ref + tilt)
            else:
                speed_f = u_cmd / cos_ref
                speed_r = speed_f
            wf_cmd, wr_cmd = turn + psi_rate, turn - psi_rate  # (20)
            setpoint[0] = (speed_f - a * wf_cmd) / r  # (21)
            setpoint[1] = (speed_f + a * wf_cmd) / r
            setpoint[2] = (speed_r - a * wr_cmd) / r
            setpoint[3] = (speed_r + a * wr_cmd) / r
        else:
            for w in range(4):
                setpoint[w] = command[w]

        # the beam end loads (9), (10) of the actual bend on the axles: the bending moment m at an
        # axle is carried as the couple +-m / (2a) by its two contacts; the transverse force R,
        # perpendicular to the chord, balances the strip's end moments, R d = m_f - m_r (the
        # massless strip's moment balance; (9) writes l for d). In an axle's frame the chord's
        # normal lies at (sin delta, cos delta): R pushes each contact by R sin(delta) / 2 along
        # its wheel and R cos(delta) / 2 across it, front and rear in opposite senses
        psi_f, psi_r = defl[0], -defl[3]
        m_f = ei2_l * (2.0 * psi_f - psi_r)
        m_r = ei2_l * (2.0 * psi_r - psi_f)
        fm_f = m_f * inv_two_a
        fm_r = m_r * inv_two_a
        half_r = 0.5 * (m_f - m_r) / defl[6]
        push_f, push_r = half_r * defl[1], -half_r * defl[4]  # along each front / rear wheel
        lat_f, lat_r = -half_r * defl[2], half_r * defl[5]  # ground force across that balances R
        load[0], load[1] = fm_f + push_f, -fm_f + push_f
        load[2], load[3] = -fm_r + push_r, fm_r + push_r

        for w in range(4):
            if wheel_dynamics:
                q = count[w] * step if quantise else theta[w]
                sensed[w] = wp[w, layout.F_C0] * xa[w] + wp[w, layout.F_C1] * xb[w]
                xa_new = wp[w, layout.F_A00] * xa[w] + wp[w, layout.F_A01] * xb[w] + wp[w, layout.F_B0] * q
                xb[w] = wp[w, layout.F_A10] * xa[w] + wp[w, layout.F_A11] * xb[w] + wp[w, layout.F_B1] * q
                xa[w] = xa_new
                err = setpoint[w] - sensed[w]
                # parked: a zero set-point on a (nearly) still wheel sets its holding brake and
                # switches its drive off, clearing the integral (a PI on quantised counts would
                # hunt a count); the gearbox is back-drivable, so it is the brake, not the drive
                # off, that holds the frame's load (physics v3)
                braked[w] = brake > 0.0 and setpoint[w] == 0.0 and abs(sensed[w]) < park_speed
                if braked[w]:
                    v = 0.0
                    xi[w] = 0.0
                else:
                    kp = wp[w, layout.K_PROPORTIONAL]
                    v_free = kp * err + wp[w, layout.K_INTEGRAL] * xi[w]  # PI (99)
                    v = min(max(v_free, -vsat), vsat)
                    # back-calculation anti-windup: while saturated the integral is pulled back so
                    # that the PI output tracks the limit, with tracking time K_P / K_I = 1/z
                    xi[w] += dt * (err + (v - v_free) / kp)
                volt[w] = v
                if braked[w]:
                    dtheta_roll[w] = 0.0  # held, provisionally: checked once the strip's tension is known
                    omega_roll[w] = 0.0
                else:
                    # the loaded rolling plant: J_eff w' = K V - C w + r_w B_x, the beam's load torque
                    # a second input held over the tick (the wheel carries its m/4)
                    torque = r * load[w]
                    dtheta_roll[w] = (
                        wp[w, layout.P_ANGLE_FROM_SPEED] * omega[w] + wp[w, layout.P_ANGLE_FROM_VOLT] * v
                        + wp[w, layout.P_ANGLE_FROM_LOAD] * torque
                    )  # fmt: skip
                    omega_roll[w] = (
                        wp[w, layout.P_SPEED_DECAY] * omega[w] + wp[w, layout.P_SPEED_FROM_VOLT] * v
                        + wp[w, layout.P_SPEED_FROM_LOAD] * torque
                    )  # fmt: skip
            else:
                sensed[w] = setpoint[w]
                dtheta_roll[w] = setpoint[w] * dt
                omega_roll[w] = setpoint[w]

        if wheel_dynamics:
            # the strip does not stretch: four driven wheels over-determine the frame's three
            # velocities by one, the chord's rate d'. The strip's axial tension T (the multiplier of
            # that constraint) pulls the axle midpoints together along the chord just enough that
            # the motion this tick ends without an along-chord mismatch (physics v3; v2 dropped the
            # mismatch with no force)
            tension = _strip_tension(
                defl,
                (dtheta_roll[0], dtheta_roll[1], dtheta_roll[2], dtheta_roll[3]),
                (sx[0], sx[1], sx[2], sx[3]),
                (sy[0], sy[1], sy[2], sy[3]),
                (braked[0], braked[1], braked[2], braked[3]),
                roll_compliance, slide_compliance, r, a, length, inv_dt, grip,
            )  # fmt: skip
            for w in range(4):
                along_t = tension[w]
                load[w] += along_t
                if braked[w]:
                    # the brake torque that stops the wheel this tick, if the brake can give it
                    torque = r * load[w]
                    free = wp[w, layout.P_SPEED_DECAY] * omega[w] + wp[w, layout.P_SPEED_FROM_LOAD] * torque
                    hold = -free / wp[w, layout.P_SPEED_FROM_LOAD]
                    if abs(hold) > brake:
                        hold = brake if hold > 0.0 else -brake  # the brake slips
                    dtheta_roll[w] = wp[w, layout.P_ANGLE_FROM_SPEED] * omega[w] + wp[w, layout.P_ANGLE_FROM_LOAD] * (
                        torque + hold
                    )
                    omega_roll[w] = free + wp[w, layout.P_SPEED_FROM_LOAD] * hold
                else:
                    torque = r * along_t
                    dtheta_roll[w] += wp[w, layout.P_ANGLE_FROM_LOAD] * torque
                    omega_roll[w] += wp[w, layout.P_SPEED_FROM_LOAD] * torque
            lat_tf, lat_tr = tension[4], tension[5]
        else:
            lat_tf, lat_tr = 0.0, 0.0
        for w in range(4):
            # the ground force rolling needs along the wheel: the quarter mass's inertia minus the
            # frame's push, m_q r_w w' - B_x
            fx[w] = qmr * (omega_roll[w] - omega[w]) * inv_dt - load[w]

        # across the wheel: the centripetal force of each quarter mass at its contact's velocity
        # (the wheel surface plus the slide along it) and the beam's transverse force
        rate0, rate1 = r * dtheta_roll[0] * inv_dt + sx[0], r * dtheta_roll[1] * inv_dt + sx[1]
        rate2, rate3 = r * dtheta_roll[2] * inv_dt + sx[2], r * dtheta_roll[3] * inv_dt + sx[3]
        turn_f = (rate1 - rate0) * inv_two_a
        turn_r = (rate3 - rate2) * inv_two_a
        fy[0] = qm * rate0 * turn_f + lat_f - lat_tf
        fy[1] = qm * rate1 * turn_f + lat_f - lat_tf
        fy[2] = qm * rate2 * turn_r + lat_r - lat_tr
        fy[3] = qm * rate3 * turn_r + lat_r - lat_tr
        slipping = False
        for w in range(4):
            demand = fx[w] * fx[w] + fy[w] * fy[w]
            peak[w] = max(peak[w], demand)
            if not friction or (sx[w] == 0.0 and sy[w] == 0.0 and demand <= limit2):
                # rolling: the wheel and its quarter mass move as one (the loaded plant above)
                dtheta[w] = dtheta_roll[w]
                omega_new[w] = omega_roll[w]
                continue
            # sliding, or about to: the wheel (J_w) and its quarter mass (m_q) part, and the ground
            # force F acts on both, +F on the mass and -r_w F on the wheel. Without F the slip
            # velocity (contact minus wheel surface) would become sigma0; F changes it by
            # compliance * F. Backward Euler on Coulomb friction: stick if the F that stops the
            # slip this tick lies inside the friction circle, else slide at mu N against the new
            # slip velocity (exact for the tick: no chatter, no energy gain)
            # A braked wheel stays locked while its contact slides (the brake, 2 N m by default, holds
            # more than the tyre's grip mu N r_w passes to it at the envs' mu <= 0.9)
            v = volt[w]
            if braked[w]:
                omega_free = 0.0
                comp_x = dt * inv_qm
            else:
                omega_free = wp[w, layout.S_SPEED_DECAY] * omega[w] + wp[w, layout.S_SPEED_FROM_VOLT] * v
                comp_x = dt * inv_qm + r * r * wp[w, layout.S_SPEED_FROM_TORQUE]
            along0 = r * omega[w] + sx[w] + dt * load[w] * inv_qm - r * omega_free
            across0 = sy[w] - dt * fy[w] * inv_qm
            comp_y = dt * inv_qm
            stick_x = -along0 / comp_x
            stick_y = -across0 / comp_y
            if stick_x * stick_x + stick_y * stick_y <= limit2:
                gx = stick_x
                sx[w], sy[w] = 0.0, 0.0
            else:
                # |sigma| = rho solves sum_i sigma0_i^2 / (rho + mu N c_i)^2 = 1 (decreasing, convex:
                # Newton from 0 climbs monotonically onto the root)
                kx, ky = limit * comp_x, limit * comp_y
                rho = 0.0
                for _ in range(30):
                    ex, ey = along0 / (rho + kx), across0 / (rho + ky)
                    g = ex * ex + ey * ey - 1.0
                    slope = 2.0 * (ex * ex / (rho + kx) + ey * ey / (rho + ky))
                    step_rho = g / slope
                    rho += step_rho
                    if step_rho <= 1e-13 * (rho + 1e-6):
                        break
                sx[w] = along0 * rho / (rho + kx)
                sy[w] = across0 * rho / (rho + ky)
                gx = -limit * sx[w] / rho
                friction_loss += limit * rho * dt
                slipping = True
            if braked[w]:
                omega_new[w] = 0.0
                dtheta[w] = 0.0
                continue
            torque = -r * gx
            omega_new[w] = omega_free + wp[w, layout.S_SPEED_FROM_TORQUE] * torque
            dtheta[w] = (
                wp[w, layout.S_ANGLE_FROM_SPEED] * omega[w] + wp[w, layout.S_ANGLE_FROM_VOLT] * v
                + wp[w, layout.S_ANGLE_FROM_TORQUE] * torque
            )  # fmt: skip

        for w in range(4):
            if wheel_dynamics:
                motor_work += wp[w, layout.TORQUE_PER_VOLT] * volt[w] * dtheta[w]
                damping_loss += wp[w, layout.DAMPING] * dtheta[w] * dtheta[w] * inv_dt
            omega[w] = omega_new[w]
            theta[w] += dtheta[w]
            new_count = math.floor(theta[w] * inv_step) if quantise else theta[w] * inv_step
            odo_rate[w] = (new_count - count[w]) * step * wp[w, layout.ODOMETRY_SCALE] * inv_dt
            count[w] = new_count
            vx[w] = r * dtheta[w] * inv_dt + sx[w]  # the contact moves with the wheel plus its slip

        if slipping:
            # a rigid axle slides sideways as one
            side_f = 0.5 * (sy[0] + sy[1])
            side_r = 0.5 * (sy[2] + sy[3])
            sy[0], sy[1], sy[2], sy[3] = side_f, side_f, side_r, side_r
            contact_slip = 0.0
            for w in range(4):
                slid = dt * math.sqrt(sx[w] * sx[w] + sy[w] * sy[w])
                wslip[w] += slid
                contact_slip += slid
            slip_distance += 0.25 * contact_slip
        else:
            side_f, side_r = 0.0, 0.0

        # the true frame, driven by the true motion of the contacts over the tick
        uf = 0.5 * (vx[0] + vx[1])
        ur = 0.5 * (vx[2] + vx[3])
        wf = (vx[1] - vx[0]) * inv_two_a
        wr = (vx[3] - vx[2]) * inv_two_a
        pose, defl, mismatch, speed, lost = _frame_tick(pose, defl, uf, ur, wf, wr, side_f, side_r, length, stop, dt)
        # the kinematic frame's along-chord mismatch and the motion lost at the stop: no force, no
        # sliding, bookkept apart from the contact slide
        mismatch_distance += abs(mismatch) * dt + a * lost
        distance += speed * dt

        # odometry: the same kinematics, driven by encoder counts alone (a tick without a count
        # changes nothing, exactly, so it is skipped)
        if odo_rate[0] != 0.0 or odo_rate[1] != 0.0 or odo_rate[2] != 0.0 or odo_rate[3] != 0.0:
            uf = 0.5 * r * (odo_rate[0] + odo_rate[1])
            ur = 0.5 * r * (odo_rate[2] + odo_rate[3])
            wf = r * (odo_rate[1] - odo_rate[0]) * inv_two_a
            wr = r * (odo_rate[3] - odo_rate[2]) * inv_two_a
            odo, odo_defl, _, _, _ = _frame_tick(odo, odo_defl, uf, ur, wf, wr, 0.0, 0.0, length, stop, dt)

    for w in range(4):
        s[layout.WHEEL_ANGLE + w] = theta[w]
        s[layout.WHEEL_SPEED + w] = omega[w]
        s[layout.ENCODER_COUNT + w] = count[w]
        s[layout.FILTER_STATE_A + w] = xa[w]
        s[layout.FILTER_STATE_B + w] = xb[w]
        s[layout.PI_INTEGRAL + w] = xi[w]
        s[layout.VOLTAGE + w] = volt[w]
        s[layout.SENSED_SPEED + w] = sensed[w]
        s[layout.SETPOINT + w] = setpoint[w]
        s[layout.SLIP_ALONG + w] = sx[w]
        s[layout.SLIP_ACROSS + w] = sy[w]
        s[layout.WHEEL_SLIP_DISTANCE + w] = wslip[w]
        if ticks > 0:
            s[layout.PEAK_TRACTION + w] = math.sqrt(peak[w]) / limit
    s[layout.X], s[layout.Y], s[layout.PHI] = pose[0], pose[1], pose[2]
    s[layout.DELTA_F], s[layout.DELTA_R] = defl[0], defl[3]
    s[layout.ODO_X], s[layout.ODO_Y], s[layout.ODO_PHI] = odo[0], odo[1], odo[2]
    s[layout.ODO_DELTA_F], s[layout.ODO_DELTA_R] = odo_defl[0], odo_defl[3]
    if mode != layout.MODE_MOTION:
        psi_ref = 0.5 * (odo_defl[0] - odo_defl[3])  # a later (u, c) command starts from the bend
        s_slow = 0.5 * (odo_defl[0] + odo_defl[3])  # and from the S-shape
    s[layout.PSI_REF] = psi_ref
    s[layout.CHORD_MISMATCH_RATE] = mismatch
    s[layout.CHORD_MISMATCH_DISTANCE] = mismatch_distance
    s[layout.MOTOR_WORK] = motor_work
    s[layout.DAMPING_LOSS] = damping_loss
    s[layout.FRICTION_LOSS] = friction_loss
    s[layout.SLIP_DISTANCE] = slip_distance
    s[layout.S_SHAPE_SLOW] = s_slow
    s[layout.DISTANCE] = distance
    s[layout.TIME] += ticks * dt
    # the true speed of O along the chord, from the true wheel speeds (what success tests judge)
    true_u_f = 0.5 * r * (omega[0] + omega[1])
    true_u_r = 0.5 * r * (omega[2] + omega[3])
    s[layout.TRUE_SPEED] = 0.5 * (true_u_f * math.cos(defl[0]) + true_u_r * math.cos(defl[3]))
    # what the robot measures: u from sensed wheel speeds, c from the odometry bend (16)
    u_f = 0.5 * r * (sensed[0] + sensed[1])
    u_r = 0.5 * r * (sensed[2] + sensed[3])
    s[layout.MEASURED_U] = 0.5 * (u_f * odo_defl[2] + u_r * odo_defl[5])
    psi_hat = 0.5 * (odo_defl[0] - odo_defl[3])
    s[layout.MEASURED_C] = 2.0 * psi_hat / (length * math.cos(psi_hat))

    finite = True
    for i in range(layout.STATE_SIZE):
        if not math.isfinite(s[i]):
            finite = False
    return finite


@nb.njit(cache=True)
def advance_serial(
    state: FloatArray, params: FloatArray, mode: int, commands: FloatArray, ticks: int, wheel_dynamics: bool,
    quantise: bool,
) -> int:  # fmt: skip
    """Advance every robot by ``ticks``, one after another. Returns how many went non-finite."""
    bad = 0
    for i in range(state.shape[0]):
        if not _advance_robot(state[i], params[i], mode, commands[i], ticks, wheel_dynamics, quantise):
            bad += 1
    return bad


@nb.njit(cache=True, parallel=True)
def advance_parallel(
    state: FloatArray, params: FloatArray, mode: int, commands: FloatArray, ticks: int, wheel_dynamics: bool,
    quantise: bool,
) -> int:  # fmt: skip
    """As :func:`advance_serial`, robots spread over all cores."""
    bad = 0
    for i in nb.prange(state.shape[0]):
        if not _advance_robot(state[i], params[i], mode, commands[i], ticks, wheel_dynamics, quantise):
            bad += 1
    return bad


@nb.njit(cache=True)
def first_invalid_command(mode: int, commands: FloatArray, params: FloatArray) -> tuple[int, int]:
    """(robot, column) of the first command that is non-finite or out of range, or (-1, -1)."""
    for i in range(commands.shape[0]):
        if mode == layout.MODE_MOTION:
            if not (abs(commands[i, 0]) <= params[i, layout.MAX_SPEED]):
                return i, 0
            if not (abs(commands[i, 1]) <= params[i, layout.C_MAX] * (1.0 + 1e-12)):
                return i, 1
        else:
            for w in range(4):
                if not (abs(commands[i, w]) <= params[i, layout.MAX_WHEEL_SPEED]):
                    return i, w
    return -1, -1


#: the layout these kernels were compiled against
_INLINED_SOURCES = source_fingerprint()


@nb.njit(cache=True)
def _compiled_sources() -> int:
    return _INLINED_SOURCES


discard_stale_kernels(__name__, _compiled_sources, _INLINED_SOURCES)
