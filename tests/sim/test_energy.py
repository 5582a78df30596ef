"""Energy in equals energy stored plus energy lost: the loaded wheels conserve what the motors put in.

The simulator keeps the books (``CFRSimulator.energy``): the motor torques' work ``K V dTheta``,
the back-EMF and viscous loss ``C omega^2 dt``, the friction work of sliding contacts, and, now,
the strip's strain energy and the kinetic energy of wheels and quarter masses. From rest,

    motor work = strain energy + kinetic energy + damping loss + friction loss

up to the integration error of the 1 kHz step. The damping loss dominates the totals (most of a
motor's work heats its winding), so each case also checks the mechanical part alone,
``motor work - damping loss`` against ``strain + kinetic + friction``: a wheel that did not feel the
beam (physics v2) would bend the frame to c_max, 2.85 J of strain energy, for no mechanical work
at all, and fail it by 100 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator, SimConfig

C_MAX = pctr_robot().frame.c_max
U_MAX = pctr_robot().max_speed

# (name, mu, phases of (seconds, "motion" (u, c) | "wheels" (four set-points)))
CASES = [
    ("bend to c_max at rest", 0.6, [(4.0, "motion", (0.0, C_MAX))]),
    ("bend to c_max at rest, sliding", 0.2, [(4.0, "motion", (0.0, C_MAX))]),
    ("straight at 0.3 m/s, then stop", 0.6, [(3.0, "motion", (0.3, 0.0)), (3.0, "motion", (0.0, 0.0))]),
    ("full voltage start, sliding", 0.2, [(3.0, "motion", (U_MAX, 0.0))]),
    ("turn at c_max, then stop", 0.6, [(5.0, "motion", (0.3, C_MAX)), (3.0, "motion", (0.0, 0.0))]),
    ("turn at c_max, sliding", 0.2, [(5.0, "motion", (0.3, C_MAX)), (3.0, "motion", (0.0, 0.0))]),
    ("S-bend in wheel mode", 0.6, [(2.0, "wheels", (3.5, 4.5, 3.5, 4.5)), (3.0, "wheels", (4.0,) * 4)]),
]


def _books(mu: float, phases: list, config: SimConfig | None = None) -> dict[str, float]:
    sim = CFRSimulator(1, pctr_robot().replace(friction_coefficient=mu), config)
    sim.reset(np.zeros((1, 3)))
    for seconds, mode, command in phases:
        if mode == "motion":
            sim.command_motion(np.array([command[0]]), np.array([command[1]]))
        else:
            sim.command_wheels(np.array([command]))
        sim.advance(round(seconds / sim.dt))
    return {name: float(value[0]) for name, value in sim.energy.items()}


@pytest.mark.parametrize(("name", "mu", "phases"), CASES, ids=[case[0] for case in CASES])
def test_motor_work_is_stored_or_lost(name: str, mu: float, phases: list) -> None:
    """Every joule the motors put in is strain, kinetic, damping or friction energy (within 1 %).

    Measured: under 0.04 % on every case but the bends at rest (0.45 % and 0.27 % sliding: the
    residual of the one-tick strip tension while the frame bends fast).
    """
    books = _books(mu, phases)
    out = books["strain_energy"] + books["kinetic_energy"] + books["damping_loss"] + books["friction_loss"]
    assert out == pytest.approx(books["motor_work"], rel=0.01)


@pytest.mark.parametrize(("name", "mu", "phases"), CASES, ids=[case[0] for case in CASES])
def test_mechanical_work_is_stored_or_lost_to_friction(name: str, mu: float, phases: list) -> None:
    """The motors' work beyond their own damping loss is the strip's, the masses' or the floor's, within 5 %.

    Measured: 1.8 % for the bend at rest (2.17 J in, 2.13 J of strain energy), under 0.3 % elsewhere.
    The tolerance has an absolute floor of 1 % of the motor work for the cases that store little.
    """
    books = _books(mu, phases)
    mechanical = books["motor_work"] - books["damping_loss"]
    kept = books["strain_energy"] + books["kinetic_energy"] + books["friction_loss"]
    assert abs(mechanical - kept) <= max(0.05 * kept, 0.01 * books["motor_work"])


def test_bending_at_rest_takes_the_strain_energy_from_the_motors() -> None:
    """Bending to c_max at rest stores (2 EI / l) psi^2 = 2.16 J, and the motors do that work and more."""
    frame = pctr_robot().frame
    books = _books(0.6, CASES[0][2])
    assert books["strain_energy"] == pytest.approx(2.0 * frame.bending_stiffness / frame.length * 0.6**2, rel=0.02)
    assert books["motor_work"] - books["damping_loss"] >= books["strain_energy"]
    assert books["friction_loss"] == 0.0  # mu = 0.6 holds the bend without sliding


def _bent_at_rest(robot=None) -> CFRSimulator:
    """A robot commanded to c_max at u = 0 for 4 s: bent, and (with brakes) parked."""
    sim = CFRSimulator(1, robot if robot is not None else pctr_robot())
    sim.reset(np.zeros((1, 3)))
    sim.command_motion(np.array([0.0]), np.array([C_MAX]))
    sim.advance(4000)
    return sim


def _bend(sim: CFRSimulator) -> float:
    return float(0.5 * (sim.deflection[0, 0] - sim.deflection[0, 1]))


def test_a_parked_bent_robot_holds_its_bend_on_its_brakes() -> None:
    """Bent to psi_max and parked, the robot holds the bend on its holding brakes at 0 V, and its
    counts do not move for 10 s: no hunting, no creep (the brakes hold 2 N m, the bend asks about
    0.7 N m of the most loaded wheel)."""
    sim = _bent_at_rest()
    assert _bend(sim) == pytest.approx(0.6, abs=0.01)
    counts, bend = sim.encoder_counts.copy(), _bend(sim)
    sim.advance(10_000)
    assert np.array_equal(sim.encoder_counts, counts)
    assert _bend(sim) == bend
    assert np.all(sim.wheel_voltages == 0.0)


def test_without_brakes_the_wheel_loops_hold_the_bend_with_voltage() -> None:
    """With no holding brake the parked wheels' PI loops carry the beam's couple: each motor then
    needs volts (the couple EI psi / (a l) = 9 N per wheel, 0.66 N m, is about 6 V of 0.105 N m/V;
    measured -7.7, 4.7, 6.4, -4.5 V after 4 s), twisting each axle's pair against the couple."""
    robot = pctr_robot().replace(holding_brake_torque=0.0)
    sim = _bent_at_rest(robot)
    assert _bend(sim) == pytest.approx(0.6, abs=0.01)
    volts = sim.wheel_voltages[0]
    assert np.all(np.abs(volts) > 3.0)
    assert np.sign(volts).tolist() == [-1.0, 1.0, 1.0, -1.0]


def test_a_brake_weaker_than_the_load_lets_the_bend_go() -> None:
    """A 0.2 N m brake cannot hold the 0.66 N m the couple asks: the parked frame unbends until its
    bend feedback wakes the loops again, and never settles at psi_max parked."""
    robot = pctr_robot().replace(holding_brake_torque=0.2)
    sim = _bent_at_rest(robot)
    lowest = min(_bend(sim) for _ in range(100) if sim.advance(100) is None)
    assert lowest < 0.6 - 0.02
