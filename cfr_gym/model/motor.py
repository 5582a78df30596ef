"""The wheel motor: torque from voltage, back-EMF and friction, and the inertia it drives.

Per wheel, a DC gear motor with its electrical time constant neglected (milliseconds against
the 70 ms mechanical one), everything reflected at the wheel axle:

.. math::
    J_w \\dot\\omega = K V - C \\omega - r_w F_x, \\qquad C = \\frac{k_t k_e}{R_a} + c_v

with ``K = k_t / R_a`` [N m/V] the stall torque per volt, ``C`` [N m s/rad] back-EMF damping plus
viscous friction (only their sum is identifiable, so the split is not modelled) and ``F_x`` the
ground's force on the wheel's contact along the wheel. The wheel's contact carries a quarter of the
robot's mass (the mass is lumped at the wheels: ``m/2`` and a yaw inertia ``(m/2) a^2`` per axle,
so each contact is an independent ``m/4`` along and across its wheel):
``m_q \\dot v = F_x + B_x`` with ``B_x`` the beam end load along the wheel.

**Rolling** (``v = r_w omega``): eliminating ``F_x`` gives the loaded plant

.. math::
    J_{eff} \\dot\\omega = K V - C \\omega + r_w B_x, \\quad J_{eff} = J_w + m_q r_w^2, \\quad
    \\frac{\\Theta}{V} = \\frac{b}{s (s + p)},\\ b = \\frac{K}{J_{eff}},\\ p = \\frac{C}{J_{eff}}

whose voltage channel is the calibrated plant of chapter V (the thesis's step tests drove straight,
where ``B_x = 0``), so ``K = b J_eff`` and ``C = p J_eff`` follow from the calibrated ``b, p``. The
beam's load torque ``r_w B_x`` is the plant's second input (physics v3): a wheel holding a bend
needs voltage, and bending the frame costs motor work (tests/sim/test_energy.py). ``B_x`` gathers the
beam's end loads (9), (10) on the contact (the couple of its axle's end moment and the along-wheel
part of the transverse force) and the strip's axial tension, the multiplier that keeps the chord
the strip's (``cfr_gym.sim.kernels``).

**Sliding**: the ground gives ``F`` (at most ``mu N``, against the contact's slip velocity) and the
wheel and its quarter mass part: ``J_w omega' = K V - C omega - r_w F_x`` turns the wheel alone and
``m_q v' = F_x + B_x`` moves the mass, so a spinning wheel speeds up on its own small inertia
while the robot lags. Both are stepped exactly over the tick with the friction force found
implicitly (stick when the force that stops the slip lies inside the friction circle).
"""

from __future__ import annotations

from dataclasses import dataclass

from cfr_gym.model.parameters import RobotParams, per_wheel


@dataclass(frozen=True)
class MotorModel:
    """Physical constants of the four wheel motors that reproduce the calibrated rolling plants.

    Attributes:
        torque_per_volt: ``K = b J_eff`` [N m/V] per wheel (LF, RF, LR, RR).
        damping: ``C = p J_eff`` [N m s/rad] per wheel: back-EMF plus viscous friction.
        wheel_inertia: ``J_w`` [kg m^2], rotor, gearbox and wheel reflected at the wheel axle.
        quarter_mass: ``m_q = m/4`` [kg] carried by each contact.
        effective_inertia: ``J_eff = J_w + m_q r_w^2`` [kg m^2], what the motor drives when rolling.
        stall_force: ``24 V K / r_w`` [N] per wheel, the ground force a stalled wheel would ask.
    """

    torque_per_volt: tuple[float, float, float, float]
    damping: tuple[float, float, float, float]
    wheel_inertia: float
    quarter_mass: float
    effective_inertia: float
    stall_force: tuple[float, float, float, float]

    def plant(self, wheel: int) -> tuple[float, float]:
        """``(b [rad/(V s^2)], p [1/s])`` of the rolling plant ``b/(s(s+p))`` these constants give."""
        return self.torque_per_volt[wheel] / self.effective_inertia, self.damping[wheel] / self.effective_inertia


def motor_model(robot: RobotParams) -> MotorModel:
    """The motor constants of ``robot`` (its wheel loops must be calibrated)."""
    wheels, frame = robot.wheels, robot.frame
    if wheels.plant_gains is None:
        raise ValueError("RobotParams.wheels is not calibrated: use calibrate_wheel_loops() or pctr_robot()")
    r = frame.wheel_radius
    quarter = frame.mass / 4.0
    j_w = wheels.wheel_inertia
    j_eff = j_w + quarter * r * r
    k = per_wheel(b * j_eff for b in wheels.plant_gains)
    c = per_wheel(p * j_eff for p in wheels.plant_poles)
    return MotorModel(
        torque_per_volt=k,
        damping=c,
        wheel_inertia=j_w,
        quarter_mass=quarter,
        effective_inertia=j_eff,
        stall_force=per_wheel(wheels.supply_voltage * kk / r for kk in k),
    )
