"""The MuJoCo engine's figures quoted in docs/benchmark.md: its cost, its contact chatter, its gap on short runs.

    python tools/mujoco_engine_figures.py               # all three
    python tools/mujoco_engine_figures.py --only cost   # or chatter, or runs

* ``cost``: wall seconds per simulated second of one robot, ``MujocoSimulator`` and ``CFRSimulator``
  (``SimConfig(engine="mujoco")`` and ``"fast"``), driving a 0.3 m/s turn at c = 2 1/m;
* ``chatter``: on a sliding turn (mu = 0.2, 0.3 m/s at c_max from rest, every contact slides from
  the first ticks), each wheel's normal force over its static load ``m g / 4``, per MuJoCo substep
  and averaged over the substeps of each 1 ms tick, for the engine's contacts and for 1 ms
  contacts (4 substeps);
* ``runs``: the pose gap between the engines after a straight drive and a turn (the figures
  ``tests/sim/test_mujoco_engine.py`` asserts).

Needs the ``mujoco`` extra.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator
from cfr_gym.sim.mujoco_engine import EngineSettings, MujocoRobot, MujocoSimulator


def cost(seconds: float = 5.0) -> None:
    for engine in ("fast", "mujoco"):
        sim = CFRSimulator(1) if engine == "fast" else MujocoSimulator(1)
        sim.reset()
        sim.command_motion(np.array([0.3]), np.array([2.0]))
        sim.advance(50)  # compile / warm up
        start = time.perf_counter()
        for _ in range(round(seconds * 20)):
            sim.advance(50)  # 20 Hz policy steps, as the envs' default
        wall = time.perf_counter() - start
        print(f"{engine:>6}: {wall / seconds:.4g} s per simulated second of one robot")
    start = time.perf_counter()
    MujocoSimulator(1).reset()
    print(f"MujocoSimulator(1) built and reset once: {time.perf_counter() - start:.3f} s")


def chatter(seconds: float = 2.0) -> None:
    robot = pctr_robot().replace(friction_coefficient=0.2)
    static = robot.frame.normal_load_per_wheel
    for label, settings in (
        ("engine contacts (2 ms, 2 substeps)", EngineSettings()),
        ("1 ms contacts (4 substeps)", EngineSettings(contact_time_constant=0.001, substeps=4)),
    ):
        engine = MujocoRobot(robot, settings)
        engine.command_motion(0.3, robot.frame.c_max)
        substep, tick, usage = [], [], []
        original = engine.contact_forces

        def recording(original=original, substep=substep) -> np.ndarray:  # type: ignore[no-untyped-def]
            forces = original()
            substep.append(forces[:, 0] / static)
            return forces

        engine.contact_forces = recording  # type: ignore[method-assign]
        for _ in range(round(seconds / engine.dt)):
            engine.advance(1)
            tick.append(engine.tick_forces[:, 0] / static)
            usage.append(engine.peak_traction.copy())
        sliding = np.linalg.norm(engine.slip, axis=1)
        s, t, u = np.array(substep[200:]), np.array(tick[100:]), np.array(usage[100:])
        print(
            f"{label}: N / (m g / 4) per substep {s.min():.2f} .. {s.max():.2f} (std {s.std():.2f}); "
            f"per tick (mean of its substeps) {t.min():.2f} .. {t.max():.2f} (std {t.std():.2f}); "
            f"traction usage per tick {u.min():.2f} .. {u.max():.2f}; slip at the end {sliding.min():.3f} m/s or more"
        )


#: the short runs of tests/sim/test_mujoco_engine.py: (label, (u [m/s], c [1/m]), duration [s])
RUNS = (("straight 0.3 m/s", (0.3, 0.0), 2.0), ("turn 0.2 m/s, c = 1 1/m", (0.2, 1.0), 2.0))


def runs() -> None:
    robot = pctr_robot()
    for label, command, seconds in RUNS:
        out = []
        for sim in (CFRSimulator(1, robot), MujocoSimulator(1, robot)):
            sim.reset()
            sim.command_motion(np.array([command[0]]), np.array([command[1]]))
            sim.advance(round(seconds / sim.dt))
            out.append((sim.true_pose[0], sim.deflection[0], sim.odometry_pose[0]))
        (fast, fast_bend, fast_odo), (mj, mj_bend, mj_odo) = out
        print(
            f"{label}, {seconds:g} s: fast O {fast[:2].round(4)}, phi {fast[2]:.4f}; MuJoCo O {mj[:2].round(4)}, "
            f"phi {mj[2]:.4f}; gap {1000 * math.hypot(*(fast[:2] - mj[:2])):.1f} mm, {abs(fast[2] - mj[2]):.4f} rad; "
            f"bend psi_m fast {0.5 * (fast_bend[0] - fast_bend[1]):.4f}, MuJoCo {0.5 * (mj_bend[0] - mj_bend[1]):.4f}"
            f" rad; odometry gap {1000 * math.hypot(*(fast_odo[:2] - mj_odo[:2])):.1f} mm"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--only", choices=["cost", "chatter", "runs"], default=None)
    args = parser.parse_args()
    for name, figure in (("cost", cost), ("chatter", chatter), ("runs", runs)):
        if args.only in (None, name):
            figure()


if __name__ == "__main__":
    main()
