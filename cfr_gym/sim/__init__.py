"""The 1 kHz plant: two axles and a bent frame, four wheel loops, encoders, odometry. Batch-first."""

from cfr_gym.sim import compile_notice

# first, before any module of the package compiles: a cold numba cache is announced (compile_notice)
compile_notice.install()

from cfr_gym.sim.sim_config import SimConfig  # noqa: E402
from cfr_gym.sim.simulator import CFRSimulator  # noqa: E402

PHYSICS_VERSION = 3
"""The simulated robot's physics, for results to record: 1 rolling wheels; 2 the friction circle and
the chord feedforward; 3 loaded wheels, the strip's tension, holding brakes (docs/model.md, CHANGELOG.md).
Results of different physics versions are not comparable."""

__all__ = ["PHYSICS_VERSION", "CFRSimulator", "SimConfig"]
