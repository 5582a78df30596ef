"""Gymnasium environments: CFRParking-v0, CFRParkingGoal-v0 and CFRPathFollow-v0."""

from cfr_gym.envs.registration import register_envs

__all__ = ["register_envs"]
