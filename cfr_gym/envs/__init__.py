"""Gymnasium environments: CFRParking-v1, CFRParkingGoal-v1 and CFRPathFollow-v1."""

from cfr_gym.envs.registration import register_envs

__all__ = ["register_envs"]
