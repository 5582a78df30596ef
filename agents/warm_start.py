"""Start a PPO run from a shipped policy: its actor weights and observation statistics, a critic warmed first.

A shipped policy holds the actor only (``policy.npz``), so the critic of the new run starts from
scratch. PPO's first updates with an untrained critic have advantages that are mostly noise and
would pull the good actor off; :class:`CriticWarmup` keeps the actor (its layers and ``log_std``)
frozen for the first steps, while the critic learns the returns of the actor as it is. The
observation statistics stay those the actor was trained with (:class:`FrozenStatistics`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.running_mean_std import RunningMeanStd

from cfr_gym.agents.locate import policy_folder_path
from cfr_gym.evaluation.array_policy import load_policy
from cfr_gym.tasks import task_of

#: the count recorded with the shipped observation statistics (they are frozen: see :class:`FrozenStatistics`)
PRIOR_OBSERVATIONS = 1_000_000


class FrozenStatistics(RunningMeanStd):
    """Observation statistics that no longer update: the shipped actor's inputs keep the scaling it learned with.

    ``VecNormalize`` updates its statistics at every step while training. Started from a shipped
    policy, that drift would change what the copied actor sees, update by update, while PPO tries to
    improve it; freezing the observation statistics (the reward's keep updating) removes that cause.
    """

    def update(self, arr: np.ndarray) -> None:
        """Nothing: the statistics are frozen."""


def actor_layers(model: Any) -> list[Any]:
    import torch

    layers = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    return [*layers, model.policy.action_net]


def warm_start(model: Any, normalizer: Any, folder: str | Path, env_id: str) -> dict[str, Any]:
    """Copy the actor and observation statistics of the shipped policy ``folder`` into a new PPO ``model``.

    ``folder``: a policy folder, or a shipped agent's name (``ppo_parking``, ``ppo_parking@1``). Refuses
    (``ValueError``) a policy of another task, algorithm or layer shapes, naming both sides. Returns what
    was copied, for the run's config.
    """
    import torch

    folder = policy_folder_path(folder, "--init-from")
    policy = load_policy(folder)
    manifest = policy.manifest
    if manifest["algo"] != "ppo" or type(model).__name__ != "PPO":
        raise ValueError(f"--init-from: only a PPO starts from a PPO policy, got {manifest['algo']} into {model}")
    if task_of(manifest["env"], older_versions=True).name != task_of(env_id).name:
        raise ValueError(f"--init-from: {folder} was trained on {manifest['env']}, not on the task of {env_id}")
    layers = actor_layers(model)
    theirs = [tuple(w.shape) for w in policy.weights]
    ours = [tuple(layer.weight.shape) for layer in layers]
    if theirs != ours:
        raise ValueError(f"--init-from: {folder}'s actor layers {theirs} differ from the config's {ours} (net_arch)")
    with torch.no_grad():
        for layer, w, b in zip(layers, policy.weights, policy.biases, strict=True):
            layer.weight.copy_(torch.as_tensor(w, dtype=torch.float32))
            layer.bias.copy_(torch.as_tensor(b, dtype=torch.float32))
    if policy.normalise:
        if normalizer is None:
            raise ValueError(f"--init-from: {folder} normalises its observations; the config must say normalize: true")
        frozen = FrozenStatistics(shape=np.shape(policy.obs_mean))
        frozen.mean = np.asarray(policy.obs_mean, dtype=np.float64).copy()
        frozen.var = np.asarray(policy.obs_var, dtype=np.float64).copy()
        frozen.count = float(PRIOR_OBSERVATIONS)
        normalizer.obs_rms = frozen
    return {"folder": str(folder), "sha256": manifest["sha256"], "env": manifest["env"]}


def critic_warmup(steps: int) -> Any:
    """A callback that freezes the actor (layers and ``log_std``) until ``steps`` environment steps."""
    from stable_baselines3.common.callbacks import BaseCallback

    class CriticWarmup(BaseCallback):
        def _actor_parameters(self) -> list[Any]:
            params = [p for layer in actor_layers(self.model) for p in layer.parameters()]
            return [*params, self.model.policy.log_std]

        def _set(self, trainable: bool) -> None:
            for parameter in self._actor_parameters():
                parameter.requires_grad_(trainable)

        def _on_training_start(self) -> None:
            self._set(steps <= 0)

        def _on_rollout_end(self) -> None:
            if self.model.num_timesteps >= steps:
                self._set(True)

        def _on_step(self) -> bool:
            return True

    return CriticWarmup()
