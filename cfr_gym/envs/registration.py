"""Registration of the environment ids with Gymnasium (called by ``import cfr_gym``)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

PARKING_STEPS = 1200  # 60 s at the default 20 Hz
PATH_STEPS = 2400  # 120 s at the default 20 Hz; the env also truncates on its own time budget


def register_envs() -> None:
    """Register CFRParking-v0, CFRParkingGoal-v0 and CFRPathFollow-v0 (idempotent)."""
    specs = [
        ("CFRParking-v0", "parking:CFRParkingEnv", "parking:CFRParkingVectorEnv", PARKING_STEPS, {}),
        ("CFRParkingGoal-v0", "parking:CFRParkingGoalEnv", "parking:CFRParkingGoalVectorEnv", PARKING_STEPS, {}),
        ("CFRPathFollow-v0", "path_follow:CFRPathFollowEnv", "path_follow:CFRPathFollowVectorEnv", PATH_STEPS, {}),
    ]  # fmt: skip
    for env_id, entry, vector_entry, steps, kwargs in specs:
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=f"cfr_gym.envs.{entry}",
            vector_entry_point=f"cfr_gym.envs.{vector_entry}",
            max_episode_steps=steps,
            kwargs=kwargs,
        )
