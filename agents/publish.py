"""A shipped PPO policy in the ecosystem's formats, beside the safe ``policy.npz``.

    python -m cfr_gym.agents.publish agents/shipped/ppo_parking

writes into the shipped folder:

* ``sb3/ppo/<env>_1/<env>.zip`` and ``sb3/ppo/<env>_1/<env>/vecnormalize.pkl``: an SB3 ``PPO`` and
  its ``VecNormalize`` statistics, loadable by ``PPO.load`` / ``VecNormalize.load``, in the layout
  of ``rl_zoo3.enjoy`` (with its ``config.yml`` and ``args.yml``). Both are pickles: load them only
  from a source you trust (``policy.npz`` is the safe form).
* ``policy.onnx``: the deterministic actor exported with ``torch.onnx`` as SB3's documentation
  shows, with the observation normalisation and the action clipping inside the graph, so that
  ``onnxruntime`` maps a raw observation to the action that ``policy.npz`` gives.

The PPO is rebuilt from ``policy.npz``: same ``net_arch`` and activation, the actor's weights
loaded layer by layer. The arrays hold the actor only, so the rebuilt model's value network and
``log_std`` are fresh (``log_std`` at the training's ``log_std_init``): its deterministic actions are
the shipped policy's, but it is not the training run's checkpoint and resuming training from it
starts the critic from scratch. The manifest records the SHA-256 of each file written here.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from cfr_gym.evaluation.array_policy import load_policy
from cfr_gym.tasks import current_env_id

ONNX_OPSET = 17
#: the model card's section on these formats (``{env}``: the env id)
MODEL_CARD_SECTION = """## Other formats

Beside the safe `policy.npz`, this folder publishes the same policy as:

- `policy.onnx`: raw observation in (`observation`, shape `(batch, obs_dim)`), clipped deterministic
  action out (`action`); the observation normalisation is inside the graph. Run it with
  `onnxruntime`; `tests/evaluation/test_shipped_formats.py` matches it to `policy.npz` within 1e-5.
- `sb3/ppo/{env}_1/{env}.zip` and `sb3/ppo/{env}_1/{env}/vecnormalize.pkl`: an SB3 `PPO` and its
  `VecNormalize` statistics, for `PPO.load` / `VecNormalize.load` or
  `python -m rl_zoo3.enjoy --algo ppo --env {env} --gym-packages cfr_gym -f <this folder>/sb3 --exp-id 1`.
  These are pickles: load them only from a source you trust.

The training run's own SB3 checkpoint is not in the repository, so the zip was **rebuilt from
`policy.npz`** (`python -m cfr_gym.agents.publish`): a PPO with the same `net_arch` and activation
whose actor layers hold the shipped weights. Its deterministic actions are this policy's; its value
network and `log_std` are freshly initialised, so it is not the training checkpoint, and resuming
training from it starts the critic from scratch.
"""


def _net_arch(policy: Any) -> list[int]:
    return [int(w.shape[0]) for w in policy.weights[:-1]]


def rebuild_ppo(folder: str | Path) -> tuple[Any, Any]:
    """An SB3 PPO (and its VecNormalize, or None) whose deterministic actor is the shipped arrays'."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import VecNormalize

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    arrays = load_policy(folder)
    manifest = arrays.manifest
    if manifest["algo"] != "ppo" or manifest["observation_keys"] is not None:
        raise ValueError(f"{folder}: only a PPO with a Box observation is rebuilt, got {manifest['algo']}")
    activation = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[manifest["activation"]]
    log_std_init = _training_log_std_init(manifest)
    venv = make_sb3_vec_env(
        current_env_id(manifest["env"]) or manifest["env"], 1, seed=0, **manifest.get("env_kwargs", {})
    )
    normalizer = None
    if manifest["normalize_observations"]:
        normalizer = VecNormalize(venv, norm_obs=True, norm_reward=False, training=False,
                                  clip_obs=manifest["clip_obs"], epsilon=manifest["epsilon"])  # fmt: skip
        obs_rms = normalizer.obs_rms
        assert isinstance(obs_rms, RunningMeanStd)  # a Box observation (checked above): one running mean
        obs_rms.mean = arrays.obs_mean.copy()
        obs_rms.var = arrays.obs_var.copy()
    policy_kwargs = {"net_arch": {"pi": _net_arch(arrays), "vf": _net_arch(arrays)}, "activation_fn": activation,
                     "log_std_init": log_std_init}  # fmt: skip
    model = PPO("MlpPolicy", normalizer or venv, policy_kwargs=policy_kwargs, seed=0, device="cpu", n_steps=64,
                batch_size=64)  # fmt: skip
    linears = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    action_net = model.policy.action_net
    assert isinstance(action_net, torch.nn.Linear)  # a Box action space: a linear head
    linears.append(action_net)
    with torch.no_grad():
        for layer, w, b in zip(linears, arrays.weights, arrays.biases, strict=True):
            layer.weight.copy_(torch.as_tensor(w, dtype=torch.float32))
            layer.bias.copy_(torch.as_tensor(b, dtype=torch.float32))
    return model, normalizer


def _training_log_std_init(manifest: dict[str, Any]) -> float:
    policy_kwargs = manifest.get("training", {}).get("algo_kwargs", {}).get("policy_kwargs", "")
    if isinstance(policy_kwargs, dict):  # recorded as a mapping
        return float(policy_kwargs.get("log_std_init", 0.0))
    text = str(policy_kwargs)  # recorded as its repr (the shipped agents' manifests)
    marker = "'log_std_init': "
    if marker in text:
        return float(text.split(marker, 1)[1].split("}", 1)[0].split(",", 1)[0])
    return 0.0


class OnnxablePolicy:
    """Factory of the torch module exported to ONNX: raw observation -> clipped deterministic action."""

    @staticmethod
    def build(model: Any, normalizer: Any) -> Any:
        import torch

        class Module(torch.nn.Module):
            # the buffers registered below
            mean: torch.Tensor
            scale: torch.Tensor
            low: torch.Tensor
            high: torch.Tensor

            def __init__(self) -> None:
                super().__init__()
                self.policy = model.policy
                obs_dim = model.observation_space.shape[0]
                if normalizer is not None:  # VecNormalize.normalize_obs, inside the graph
                    mean, var, eps = normalizer.obs_rms.mean, normalizer.obs_rms.var, normalizer.epsilon
                    scale, self.clip = 1.0 / np.sqrt(var + eps), float(normalizer.clip_obs)
                else:
                    mean, scale, self.clip = np.zeros(obs_dim), np.ones(obs_dim), 1e9
                self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
                self.register_buffer("scale", torch.as_tensor(scale, dtype=torch.float32))
                # the env's action space: speed in [0, 1] for a forward-only policy, as SB3 clips it
                self.register_buffer("low", torch.as_tensor(model.action_space.low, dtype=torch.float32))
                self.register_buffer("high", torch.as_tensor(model.action_space.high, dtype=torch.float32))

            def forward(self, observation: torch.Tensor) -> torch.Tensor:
                x = torch.clamp((observation - self.mean) * self.scale, -self.clip, self.clip)
                actions, _, _ = self.policy(x, deterministic=True)
                return torch.maximum(torch.minimum(actions, self.high), self.low)

        return Module().eval()


def export_onnx(model: Any, normalizer: Any, path: Path) -> Path:
    """The actor as ONNX (input ``observation`` ``(batch, obs_dim)``, output ``action``)."""
    import torch

    module = OnnxablePolicy.build(model, normalizer)
    dummy = torch.zeros((1, model.observation_space.shape[0]), dtype=torch.float32)
    torch.onnx.export(module, (dummy,), str(path), opset_version=ONNX_OPSET, input_names=["observation"],
                      output_names=["action"], dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
                      dynamo=False)  # fmt: skip
    return path


def publish(folder: str | Path) -> dict[str, str]:
    """Write the SB3 zip, VecNormalize statistics (zoo layout too) and ONNX into ``folder``; returns their hashes."""
    import yaml

    root = Path(folder)
    model, normalizer = rebuild_ppo(root)
    manifest_file = root / "manifest.json"
    manifest = json.loads(manifest_file.read_text())
    env_id = manifest["env"]
    sb3_dir = root / "sb3"
    if sb3_dir.exists():
        shutil.rmtree(sb3_dir)
    zoo = sb3_dir / "ppo" / f"{env_id}_1"  # rl_zoo3's layout: <folder>/<algo>/<env>_<exp id>/
    (zoo / env_id).mkdir(parents=True)
    model.save(zoo / f"{env_id}.zip")
    written = [zoo / f"{env_id}.zip"]
    if normalizer is not None:
        normalizer.save(str(zoo / env_id / "vecnormalize.pkl"))
        written.append(zoo / env_id / "vecnormalize.pkl")
    env_kwargs = manifest.get("env_kwargs", {})
    zoo_config = {"normalize": normalizer is not None, "n_envs": 1, "policy": "MlpPolicy", "env_kwargs": env_kwargs}
    (zoo / env_id / "config.yml").write_text(yaml.safe_dump(zoo_config))
    (zoo / env_id / "args.yml").write_text(yaml.safe_dump({"env": env_id, "algo": "ppo", "env_kwargs": env_kwargs}))
    written += [zoo / env_id / "config.yml", zoo / env_id / "args.yml"]
    written.append(export_onnx(model, normalizer, root / "policy.onnx"))
    hashes = {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in written}
    manifest["published"] = {
        "note": "rebuilt from policy.npz: the actor is the shipped one; the value network and log_std are fresh",
        "sha256": hashes,
    }
    manifest_file.write_text(json.dumps(manifest, indent=2) + "\n")
    return hashes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("folders", nargs="+", type=Path)
    for folder in parser.parse_args().folders:
        print(folder, json.dumps(publish(folder), indent=1))


if __name__ == "__main__":
    main()
