"""Shipped policies as plain arrays: no pickle, no torch needed to run them, tampering detected.

A shipped policy is a folder:

* ``policy.npz``: the actor network's weights and the observation-normalisation statistics, read
  with ``numpy.load(allow_pickle=False)`` (arrays only: loading cannot run code);
* ``manifest.json``: format version, env id and kwargs, algorithm, layer layout, activation, how
  actions are squashed, and the SHA-256 of ``policy.npz``;
* ``MODEL_CARD.md``: how it was trained and how it scores.

:func:`load_policy` refuses a folder whose manifest is of another version, whose weights do not
match their hash (tampered) or cannot be read (truncated), or whose shapes disagree with the
manifest, each with a ``ValueError`` saying which.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FORMAT = "cfr-gym-policy"
FORMAT_VERSION = 1
ACTIVATIONS = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}

FloatArray = NDArray[np.float64]


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


class ArrayPolicy:
    """A feed-forward actor in NumPy with SB3's ``predict()``.

    ``obs -> clip((obs - mean) / sqrt(var + eps), -clip, clip) -> hidden layers (activation) ->
    output layer -> tanh (SAC, TD3) or clip to [-1, 1] (PPO's deterministic mean)``.
    """

    def __init__(self, manifest: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        self.manifest = manifest
        layers = manifest["layers"]
        self.weights = [np.asarray(arrays[f"w{i}"], dtype=np.float64) for i in range(layers)]
        self.biases = [np.asarray(arrays[f"b{i}"], dtype=np.float64) for i in range(layers)]
        self.activation = ACTIVATIONS[manifest["activation"]]
        self.squash = manifest["squash"]
        self.normalise = bool(manifest["normalize_observations"])
        self.obs_mean = np.asarray(arrays["obs_mean"], dtype=np.float64)
        self.obs_var = np.asarray(arrays["obs_var"], dtype=np.float64)
        self.clip_obs = float(manifest["clip_obs"])
        self.epsilon = float(manifest["epsilon"])
        self.obs_dim = self.weights[0].shape[1]
        self.action_dim = self.weights[-1].shape[0]

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        x = obs[None, :] if single else obs
        if x.shape[1] != self.obs_dim:
            raise ValueError(f"observation must have {self.obs_dim} entries, got {x.shape[1]}")
        if self.normalise:
            x = np.clip((x - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs, self.clip_obs)
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            x = self.activation(x @ w.T + b)
        y = x @ self.weights[-1].T + self.biases[-1]
        y = np.tanh(y) if self.squash == "tanh" else np.clip(y, -1.0, 1.0)
        action = y.astype(np.float32)
        return (action[0] if single else action), state


def load_policy(folder: str | Path, env: Any = None) -> ArrayPolicy:
    """Load a shipped policy folder, refusing a wrong version, a tampered or truncated file, or bad shapes."""
    root = Path(folder)
    manifest_file, weights_file = root / "manifest.json", root / "policy.npz"
    if not manifest_file.is_file() or not weights_file.is_file():
        raise ValueError(f"{root} is not a shipped policy: it needs manifest.json and policy.npz")
    try:
        manifest = json.loads(manifest_file.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{manifest_file}: not valid JSON ({exc})") from None
    if manifest.get("format") != FORMAT or manifest.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{manifest_file}: format {manifest.get('format')!r} version {manifest.get('format_version')!r}; "
            f"this cfr-gym reads {FORMAT!r} version {FORMAT_VERSION}"
        )
    if sha256(weights_file) != manifest.get("sha256"):
        raise ValueError(f"{weights_file}: SHA-256 does not match the manifest: the file was modified or truncated")
    try:
        with np.load(weights_file, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
        raise ValueError(f"{weights_file}: cannot be read ({exc})") from None
    layers = manifest.get("layers", 0)
    expected = {f"w{i}" for i in range(layers)} | {f"b{i}" for i in range(layers)} | {"obs_mean", "obs_var"}
    if set(arrays) != expected:
        raise ValueError(f"{weights_file}: arrays {sorted(arrays)} do not match the manifest's {sorted(expected)}")
    for i in range(layers):
        w, b = arrays[f"w{i}"], arrays[f"b{i}"]
        if w.ndim != 2 or b.shape != (w.shape[0],) or (i and w.shape[1] != arrays[f"w{i - 1}"].shape[0]):
            raise ValueError(f"{weights_file}: layer {i} has inconsistent shapes {w.shape}, {b.shape}")
    policy = ArrayPolicy(manifest, arrays)
    if env is not None:
        space = env.observation_space if hasattr(env, "observation_space") else None
        if space is not None and tuple(space.shape)[-1:] != (policy.obs_dim,):
            raise ValueError(f"policy expects {policy.obs_dim} observations, the env gives {space.shape}")
    return policy


def shipped_dir() -> Path:
    """The folder of the shipped policies (``agents/shipped`` in the repository, package data when installed).

    Found without importing the agents package (the training layer sits above this one).
    """
    spec = importlib.util.find_spec("cfr_gym.agents")
    if spec is None or not spec.submodule_search_locations:
        raise ValueError("cfr_gym.agents is not installed: the shipped policies cannot be found")
    return Path(next(iter(spec.submodule_search_locations))) / "shipped"


def shipped_policies() -> dict[str, Path]:
    """Name -> folder of every shipped policy (each folder holds weights, a manifest and a model card)."""
    folder = shipped_dir()
    if not folder.is_dir():
        return {}
    return {p.name: p for p in sorted(folder.iterdir()) if (p / "manifest.json").is_file()}


def shipped_loader(name: str) -> Callable[[Any], ArrayPolicy]:
    """A factory ``env -> policy`` for shipped policy ``name``."""
    folder = shipped_policies()[name]
    return lambda env: load_policy(folder, env)
