"""The 1 kHz plant: two axles and a bent frame, four wheel loops, encoders, odometry. Batch-first."""

from cfr_gym.sim.discretise import SimConfig
from cfr_gym.sim.simulator import CFRSimulator

__all__ = ["CFRSimulator", "SimConfig"]
