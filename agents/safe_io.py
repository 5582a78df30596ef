"""Export of a trained SB3 actor as a shipped policy folder (the format: :mod:`cfr_gym.evaluation.array_policy`)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from cfr_gym.evaluation.array_policy import FORMAT, FORMAT_VERSION, RESIDUAL_FIELD, load_policy, policy_digest

__all__ = ["export_policy", "load_policy"]


def is_sbx(model: Any) -> bool:
    """Whether ``model`` is an SBX (JAX) algorithm rather than an SB3 (torch) one."""
    return type(model).__module__.split(".")[0] == "sbx"


def observation_keys(model: Any) -> list[str] | None:
    """The order in which SB3 flattens a Dict observation (its CombinedExtractor's; SBX's: the space's
    own key order), or None for a Box."""
    if not hasattr(model.observation_space, "spaces"):
        return None
    if is_sbx(model):
        return list(model.observation_space.spaces)
    policy = model.policy
    extractor = policy.actor.features_extractor if hasattr(policy, "actor") else policy.features_extractor
    return list(extractor.extractors.keys())


def export_policy(
    model: Any,
    vec_normalize: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    folder: str | Path,
    extra: dict[str, Any],
    residual: dict[str, Any] | None = None,
) -> Path:
    """Write ``model``'s deterministic actor (SB3 PPO, SAC, TD3 or sb3-contrib TQC; SBX SAC, TD3 or TQC) as a
    shipped policy folder.

    ``residual`` (``{"base", "scale", "observe_base_action"}``): the actor is a correction trained
    through :class:`cfr_gym.agents.residual.ResidualPolicyWrapper`; the record goes into the
    manifest (hashed with the weights) and the folder loads as the whole controller
    (:class:`cfr_gym.evaluation.residual_policy.ResidualPolicy`).
    """
    root = Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    algo = type(model).__name__.lower()
    arrays, layers, activation, squash = (_sbx_actor if is_sbx(model) else _torch_actor)(model, algo)
    obs_dim = arrays["w0"].shape[1]
    keys = observation_keys(model)
    if vec_normalize is not None and vec_normalize.norm_obs:
        rms = vec_normalize.obs_rms
        if keys is not None:
            if set(vec_normalize.norm_obs_keys) != set(keys):
                raise ValueError(f"a Dict observation exports only with every key normalised or none: {keys}")
            arrays["obs_mean"] = np.concatenate([np.ravel(rms[k].mean) for k in keys]).astype(np.float64)
            arrays["obs_var"] = np.concatenate([np.ravel(rms[k].var) for k in keys]).astype(np.float64)
        else:
            arrays["obs_mean"] = np.asarray(rms.mean, dtype=np.float64)
            arrays["obs_var"] = np.asarray(rms.var, dtype=np.float64)
        clip_obs, epsilon, normalise = float(vec_normalize.clip_obs), float(vec_normalize.epsilon), True
    else:
        arrays["obs_mean"], arrays["obs_var"] = np.zeros(obs_dim), np.ones(obs_dim)
        clip_obs, epsilon, normalise = 1e9, 0.0, False
    weights_file = root / "policy.npz"
    np.savez(weights_file, **arrays)
    manifest = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "env": env_id,
        "env_kwargs": env_kwargs,
        "algo": algo,
        "layers": layers,
        "activation": activation,
        "squash": squash,
        "normalize_observations": normalise,
        "clip_obs": clip_obs,
        "epsilon": epsilon,
        "observation_keys": keys,
    }
    if residual is not None:
        manifest[RESIDUAL_FIELD] = dict(residual)
    manifest["sha256"] = policy_digest(json.loads(json.dumps(manifest, default=str)), weights_file)
    manifest.update(extra)
    (root / "manifest.json").write_text(json.dumps(manifest, indent=2, default=str) + "\n")
    return root


Actor = tuple[dict[str, Any], int, str, str]


def _torch_actor(model: Any, algo: str) -> Actor:
    """An SB3 model's deterministic actor: its linear layers as arrays, their count, the activation, the squash."""
    import torch

    policy = model.policy
    if algo == "ppo":
        modules = [m for m in policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)] + [policy.action_net]
        act = type(next(m for m in policy.mlp_extractor.policy_net if not isinstance(m, torch.nn.Linear)))
        squash = "clip"
    elif algo in ("sac", "tqc"):  # TQC's actor is SAC's (sb3-contrib); only the critics differ
        modules = [m for m in policy.actor.latent_pi if isinstance(m, torch.nn.Linear)] + [policy.actor.mu]
        act = type(next(m for m in policy.actor.latent_pi if not isinstance(m, torch.nn.Linear)))
        squash = "tanh"
    elif algo == "td3":
        modules = [m for m in policy.actor.mu if isinstance(m, torch.nn.Linear)]
        act = type(next(m for m in policy.actor.mu if not isinstance(m, torch.nn.Linear)))
        squash = "tanh"
    else:
        raise ValueError(f"cannot export a {type(model).__name__}: PPO, SAC, TQC and TD3 only")
    activation = {torch.nn.Tanh: "tanh", torch.nn.ReLU: "relu"}.get(act)
    if activation is None:
        raise ValueError(f"activation {act.__name__} is not supported (Tanh, ReLU)")
    arrays: dict[str, Any] = {}
    for i, m in enumerate(modules):
        arrays[f"w{i}"] = m.weight.detach().cpu().numpy().astype(np.float64)
        arrays[f"b{i}"] = m.bias.detach().cpu().numpy().astype(np.float64)
    return arrays, len(modules), activation, squash


def _sbx_actor(model: Any, algo: str) -> Actor:
    """An SBX SAC / TQC (the squashed Gaussian's mean) or TD3 deterministic actor, as :func:`_torch_actor`'s
    (``w`` as (out, in), as torch stores them; flax keeps (in, out))."""
    if algo not in ("sac", "tqc", "td3"):
        raise ValueError(f"cannot export an SBX {type(model).__name__}: SAC, TQC and TD3 only")
    actor = model.policy.actor
    name = getattr(actor.activation_fn, "__name__", "")
    activation = {"relu": "relu", "tanh": "tanh"}.get(name)
    if activation is None:
        raise ValueError(f"activation {name or actor.activation_fn!r} is not supported (tanh, relu)")
    params = model.policy.actor_state.params["params"]
    # flax names the Dense layers in call order: the hidden ones, then the mean (SAC / TQC: then the log std)
    layers = len(actor.net_arch) + 1
    arrays: dict[str, Any] = {}
    for i in range(layers):
        dense = params[f"Dense_{i}"]
        arrays[f"w{i}"] = np.asarray(dense["kernel"], dtype=np.float64).T
        arrays[f"b{i}"] = np.asarray(dense["bias"], dtype=np.float64)
    return arrays, layers, activation, "tanh"
