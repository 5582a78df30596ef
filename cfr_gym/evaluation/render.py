"""``cfr-gym render``: one episode of a policy as an animated GIF."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from cfr_gym.envs.env_base import CFRBaseEnv
from cfr_gym.evaluation.policies import parse_policies
from cfr_gym.tasks import TASKS


def default_policies() -> dict[str, str]:
    """Each registered task's env id -> the policy ``cfr-gym render`` shows by default (read now: a task
    registered after import is included)."""
    return {task.env_id: task.render_policy for task in TASKS.values()}


def render_episode(
    env_id: str, policy: str | None, out: str | Path, seed: int = 0, max_seconds: float = 60.0, every: int = 4
) -> int:
    """Render one episode (every ``every``-th frame) to the GIF ``out``; returns the frame count."""
    from PIL import Image

    import cfr_gym  # noqa: F401

    defaults = default_policies()
    if env_id not in defaults:
        raise ValueError(f"env must be one of {sorted(defaults)}, got {env_id!r}")
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    spec = parse_policies(policy or defaults[env_id], [])[0]
    env = gym.make(env_id, render_mode="rgb_array")
    assert isinstance(env.unwrapped, CFRBaseEnv)  # env_id is a cfr-gym task's (checked above)
    step_seconds = env.unwrapped.step_seconds

    def frame() -> Image.Image:
        rgb = env.render()
        assert isinstance(rgb, np.ndarray)  # render_mode="rgb_array": one RGB array
        return Image.fromarray(rgb)

    controller = spec.build(env)
    obs, info = env.reset(seed=seed)
    if hasattr(controller, "reset"):
        controller.reset(info)
    frames = [frame()]
    steps = int(max_seconds / step_seconds)
    for step in range(steps):
        action, _ = controller.predict(obs, deterministic=True)
        obs, _, terminated, truncated, _ = env.step(action)
        if step % every == 0 or terminated or truncated:
            frames.append(frame())
        if terminated or truncated:
            break
    env.close()
    duration_ms = int(1000 * every * step_seconds)
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=duration_ms, loop=0)
    return len(frames)
