"""Shipped policies as plain arrays: no pickle, no torch needed to run them, tampering detected.

A shipped policy is a folder:

* ``policy.npz``: the actor network's weights and the observation-normalisation statistics, read
  with ``numpy.load(allow_pickle=False)`` (arrays only: loading cannot run code);
* ``manifest.json``: format version, env id and kwargs, algorithm, layer layout, activation, how
  actions are squashed, observation normalisation, the order in which a ``Dict`` observation is
  flattened (``observation_keys``, goal-conditioned policies only), and ``sha256``: the SHA-256 of
  the canonical JSON of every one of those fields (:data:`ACTION_FIELDS`) followed by the bytes of
  ``policy.npz``, so that editing any field that changes the actions is detected;
* ``MODEL_CARD.md``: how it was trained and how it scores.

:func:`load_policy` refuses a folder whose manifest is of another version, lacks a field (named),
whose weights or action fields do not match their hash (tampered) or cannot be read (truncated),
whose sizes exceed :data:`MAX_LAYERS` / :data:`MAX_ARRAY_BYTES` (the file's size checked before it
is hashed, each array's declared shape and dtype before it is read), whose shapes disagree with the
manifest, or whose values are nonsense (a NaN or infinite weight, a negative variance, ``clip_obs``
<= 0, ``epsilon`` < 0), each with a ``ValueError`` saying which file and field.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import math
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

FORMAT = "cfr-gym-policy"
FORMAT_VERSION = 2
ACTIVATIONS: dict[str, Callable[[NDArray[np.float64]], NDArray[np.float64]]] = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
}
SQUASHES = ("tanh", "clip")
#: the manifest fields that change the actions: all covered by ``sha256`` with the weights
ACTION_FIELDS = (
    "format", "format_version", "env", "env_kwargs", "algo", "layers", "activation", "squash",
    "normalize_observations", "clip_obs", "epsilon", "observation_keys",
)  # fmt: skip
#: fields every manifest must carry (``observation_keys`` is null for a Box observation)
REQUIRED_FIELDS = (*ACTION_FIELDS, "sha256")
#: an optional field that changes the actions: a residual agent's base law and scale
#: (:mod:`cfr_gym.evaluation.residual_policy`); hashed with the others when present
RESIDUAL_FIELD = "residual"
MAX_LAYERS = 64
MAX_ARRAY_BYTES = 256 * 2**20  # the unpacked arrays together; the shipped ones hold under 1 MiB
MAX_MANIFEST_BYTES = 2**20
#: ``policy.npz`` on disk: its arrays and the zip's headers
MAX_WEIGHTS_FILE_BYTES = MAX_ARRAY_BYTES + 2**20
#: how many arrays a ``policy.npz`` may hold (two per layer, and the statistics)
MAX_ARRAYS = 2 * MAX_LAYERS + 2

FloatArray = NDArray[np.float64]


def _hash_file(digest: Any, path: Path) -> Any:
    with path.open("rb") as file:
        for block in iter(lambda: file.read(2**20), b""):
            digest.update(block)
    return digest


def sha256(path: Path) -> str:
    """Hex SHA-256 of a file (read in blocks: memory does not grow with its size)."""
    return _hash_file(hashlib.sha256(), path).hexdigest()


def policy_digest(manifest: dict[str, Any], weights_file: Path) -> str:
    """Hex SHA-256 of the canonical JSON of the manifest's :data:`ACTION_FIELDS`, a newline, and the weights."""
    fields = {key: manifest.get(key) for key in ACTION_FIELDS}
    if RESIDUAL_FIELD in manifest:  # absent: the digest of a manifest written before the field existed
        fields[RESIDUAL_FIELD] = manifest[RESIDUAL_FIELD]
    canonical = json.dumps(fields, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()
    return _hash_file(hashlib.sha256(canonical + b"\n"), weights_file).hexdigest()


def flatten_observation(observation: Any, keys: list[str] | None) -> np.ndarray:
    """A Box observation as is; a Dict observation's entries concatenated in ``keys`` order (SB3's order)."""
    if keys is None:
        return np.asarray(observation, dtype=np.float64)
    if not isinstance(observation, dict):
        raise ValueError(f"this policy takes a Dict observation with keys {keys}, got {type(observation).__name__}")
    parts = [np.asarray(observation[k], dtype=np.float64) for k in keys]
    batch = parts[0].ndim > 1
    return np.concatenate([p.reshape(p.shape[0], -1) if batch else p.reshape(-1) for p in parts], axis=-1)


class ArrayPolicy:
    """A feed-forward actor in NumPy with SB3's ``predict()``.

    ``obs -> clip((obs - mean) / sqrt(var + eps), -clip, clip) -> hidden layers (activation) ->
    output layer -> tanh (SAC, TD3) or clip to [-1, 1] (PPO's deterministic mean)``. A policy trained
    with ``forward_only=True`` acts in that env's space (speed in [0, 1]): PPO's mean is clipped to it
    and SAC/TD3's tanh output rescaled onto it, as SB3 does.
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
        self.observation_keys: list[str] | None = manifest.get("observation_keys")
        # a policy trained forward-only (u in [0, u_max]) keeps that class wherever it runs
        forward_only = bool((manifest.get("env_kwargs") or {}).get("forward_only", False))
        self.action_low = np.full(self.action_dim, -1.0)
        if forward_only:
            self.action_low[0] = 0.0
        self.action_high = np.ones(self.action_dim)

    @property
    def action_space(self) -> Any:
        """The ``Box`` the actions lie in: [-1, 1] per entry, [0, 1] for the speed of a forward-only policy."""
        from gymnasium import spaces

        return spaces.Box(self.action_low.astype(np.float32), self.action_high.astype(np.float32))

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = flatten_observation(observation, self.observation_keys)
        single = obs.ndim == 1
        x = obs[None, :] if single else obs
        if x.shape[1] != self.obs_dim:
            raise ValueError(f"observation must have {self.obs_dim} entries, got {x.shape[1]}")
        if self.normalise:
            x = np.clip((x - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs, self.clip_obs)
        for w, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            x = self.activation(x @ w.T + b)
        y = x @ self.weights[-1].T + self.biases[-1]
        if self.squash == "tanh":  # SAC/TD3 rescale the squashed output from [-1, 1] onto the action space
            y = self.action_low + 0.5 * (np.tanh(y) + 1.0) * (self.action_high - self.action_low)
        action = np.clip(y, self.action_low, self.action_high).astype(np.float32)
        return (action[0] if single else action), state


def _read_manifest(manifest_file: Path) -> dict[str, Any]:
    if manifest_file.stat().st_size > MAX_MANIFEST_BYTES:
        raise ValueError(f"{manifest_file}: larger than {MAX_MANIFEST_BYTES} bytes: not a policy manifest")
    try:
        manifest = json.loads(manifest_file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{manifest_file}: not valid JSON ({exc})") from None
    if not isinstance(manifest, dict):
        raise ValueError(f"{manifest_file}: must hold a JSON object")
    if manifest.get("format") != FORMAT or manifest.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{manifest_file}: format {manifest.get('format')!r} version {manifest.get('format_version')!r}; "
            f"this cfr-gym reads {FORMAT!r} version {FORMAT_VERSION}"
        )
    missing = [key for key in REQUIRED_FIELDS if key not in manifest]
    if missing:
        raise ValueError(f"{manifest_file}: missing field(s) {missing}; a manifest needs {list(REQUIRED_FIELDS)}")
    layers = manifest["layers"]
    if isinstance(layers, bool) or not isinstance(layers, int) or not 1 <= layers <= MAX_LAYERS:
        raise ValueError(f"{manifest_file}: field 'layers' must be an integer in [1, {MAX_LAYERS}], got {layers!r}")
    if manifest["activation"] not in ACTIVATIONS:
        raise ValueError(f"{manifest_file}: field 'activation' must be one of {sorted(ACTIVATIONS)}")
    if manifest["squash"] not in SQUASHES:
        raise ValueError(f"{manifest_file}: field 'squash' must be one of {list(SQUASHES)}")
    keys = manifest["observation_keys"]
    if keys is not None and not (isinstance(keys, list) and keys and all(isinstance(k, str) for k in keys)):
        raise ValueError(f"{manifest_file}: field 'observation_keys' must be null or a list of names, got {keys!r}")
    if not isinstance(manifest["normalize_observations"], bool):
        raise ValueError(f"{manifest_file}: field 'normalize_observations' must be true or false")
    for key, low, strict in (("clip_obs", 0.0, True), ("epsilon", 0.0, False)):
        value = manifest[key]
        number = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        if not number or value < low or (strict and value == low):
            bound = f"> {low}" if strict else f">= {low}"
            raise ValueError(f"{manifest_file}: field {key!r} must be a finite number {bound}, got {value!r}")
    return manifest


def _declared_arrays(archive: zipfile.ZipFile, weights_file: Path) -> None:
    """Check every ``.npy`` header (dtype and shape) against the bounds before any array is allocated."""
    entries = archive.infolist()
    if len(entries) > MAX_ARRAYS:
        raise ValueError(f"{weights_file}: {len(entries)} arrays, more than the {MAX_ARRAYS} a policy may hold")
    declared = 0
    for info in entries:
        with archive.open(info) as member:
            try:
                version = np.lib.format.read_magic(member)
                header = (
                    np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                )
                shape, _, dtype = header(member)
            except ValueError as exc:
                raise ValueError(f"{weights_file}: {info.filename} is not a NumPy array ({exc})") from None
        if dtype.hasobject or dtype.kind not in "fiu":
            raise ValueError(f"{weights_file}: {info.filename} holds {dtype}, not numbers")
        declared += math.prod(shape) * dtype.itemsize
        if declared > MAX_ARRAY_BYTES:
            raise ValueError(
                f"{weights_file}: {info.filename} declares shape {shape}: more than the {MAX_ARRAY_BYTES} bytes "
                "of arrays allowed"
            )


def _read_arrays(weights_file: Path) -> dict[str, np.ndarray]:
    try:
        with zipfile.ZipFile(weights_file) as archive:
            unpacked = sum(info.file_size for info in archive.infolist())
            if unpacked > MAX_ARRAY_BYTES:
                raise ValueError(f"{weights_file}: {unpacked} bytes of arrays, more than the {MAX_ARRAY_BYTES} allowed")
            _declared_arrays(archive, weights_file)
        with np.load(weights_file, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"{weights_file}: cannot be read ({exc})") from None
    except ValueError as exc:
        if "allowed" in str(exc):
            raise
        raise ValueError(f"{weights_file}: cannot be read ({exc})") from None


def load_policy(folder: str | Path, env: Any = None) -> Any:
    """Load a shipped policy folder, refusing a wrong version, a missing field, a tampered or truncated file,
    sizes beyond the bounds, or bad shapes. The folder of an agent shipped with several training
    seeds (``family.json``) gives its default seed.

    Returns an :class:`ArrayPolicy`, or for a manifest with a ``residual`` record a
    :class:`~cfr_gym.evaluation.residual_policy.ResidualPolicy` over it (that one needs ``env``:
    its base law is built from the env it acts in)."""
    root = Path(folder)
    if (root / FAMILY_FILE).is_file() and not (root / "manifest.json").is_file():
        root = read_family(root).default_folder  # a shipped agent's folder: its default seed
    manifest_file, weights_file = root / "manifest.json", root / "policy.npz"
    if not manifest_file.is_file() or not weights_file.is_file():
        raise ValueError(f"{root} is not a shipped policy: it needs manifest.json and policy.npz")
    manifest = _read_manifest(manifest_file)
    size = weights_file.stat().st_size
    if size > MAX_WEIGHTS_FILE_BYTES:
        raise ValueError(f"{weights_file}: {size} bytes, more than the {MAX_WEIGHTS_FILE_BYTES} allowed")
    if policy_digest(manifest, weights_file) != manifest["sha256"]:
        raise ValueError(
            f"{weights_file}: SHA-256 does not match the manifest: the file or a field that changes the actions "
            f"was modified or truncated (the hash covers the file and {', '.join(ACTION_FIELDS)})"
        )
    arrays = _read_arrays(weights_file)
    layers = manifest["layers"]
    expected = {f"w{i}" for i in range(layers)} | {f"b{i}" for i in range(layers)} | {"obs_mean", "obs_var"}
    if set(arrays) != expected:
        raise ValueError(f"{weights_file}: arrays {sorted(arrays)} do not match the manifest's {sorted(expected)}")
    for i in range(layers):
        w, b = arrays[f"w{i}"], arrays[f"b{i}"]
        if w.ndim != 2 or b.shape != (w.shape[0],) or (i and w.shape[1] != arrays[f"w{i - 1}"].shape[0]):
            raise ValueError(f"{weights_file}: layer {i} has inconsistent shapes {w.shape}, {b.shape}")
    if arrays["obs_mean"].shape != (arrays["w0"].shape[1],) or arrays["obs_var"].shape != arrays["obs_mean"].shape:
        raise ValueError(f"{weights_file}: obs_mean and obs_var must have {arrays['w0'].shape[1]} entries")
    for name, array in arrays.items():
        if not np.isfinite(array).all():
            raise ValueError(f"{weights_file}: array {name!r} holds NaN or infinite values")
    if (arrays["obs_var"] < 0).any() or (manifest["epsilon"] == 0 and (arrays["obs_var"] == 0).any()):
        raise ValueError(f"{weights_file}: array 'obs_var' must hold variances > 0 (>= 0 with epsilon > 0)")
    policy = ArrayPolicy(manifest, arrays)
    if RESIDUAL_FIELD in manifest:
        return _residual_policy(policy, manifest, manifest_file, env)
    if env is not None:
        check_observation_space(policy, getattr(env, "observation_space", None))
    return policy


def _residual_policy(actor: ArrayPolicy, manifest: dict[str, Any], manifest_file: Path, env: Any) -> Any:
    from cfr_gym.evaluation.residual_policy import ResidualPolicy, check_residual_record
    from cfr_gym.tasks import task_of

    try:
        task = task_of(str(manifest["env"])).name
    except ValueError:
        task = None
    record = check_residual_record(manifest[RESIDUAL_FIELD], str(manifest_file), task)
    if env is None:
        raise ValueError(f"{manifest_file}: a residual policy needs the env it acts in (its base law is built from it)")
    space = getattr(env, "observation_space", None)
    extra = int(np.prod(env.action_space.shape)) if record["observe_base_action"] else 0
    if space is None or getattr(space, "spaces", None) is not None or tuple(space.shape) != (actor.obs_dim - extra,):
        raise ValueError(f"residual policy expects {actor.obs_dim - extra} observations, the env gives {space}")
    return ResidualPolicy(env, actor, record["base"], record["scale"], record["observe_base_action"],
                          record.get("fade_distance"))  # fmt: skip


def check_observation_space(policy: ArrayPolicy, space: Any) -> None:
    """Refuse an env whose observations do not fit the policy (size, or Dict keys for a goal-conditioned one)."""
    if space is None:
        return
    keys = policy.observation_keys
    spaces = getattr(space, "spaces", None)
    if keys is None:
        if spaces is not None or tuple(space.shape)[-1:] != (policy.obs_dim,):
            raise ValueError(f"policy expects {policy.obs_dim} observations, the env gives {space}")
        return
    if not isinstance(spaces, dict) or set(keys) - set(spaces):
        raise ValueError(f"policy expects a Dict observation with keys {keys}, the env gives {space}")
    size = sum(int(np.prod(spaces[k].shape)) for k in keys)
    if size != policy.obs_dim:
        raise ValueError(f"policy expects {policy.obs_dim} observations from {keys}, the env gives {size}")


def shipped_dir() -> Path:
    """The folder of the shipped policies (``agents/shipped`` in the repository, package data when installed).

    Found without importing the agents package (the training layer sits above this one).
    """
    spec = importlib.util.find_spec("cfr_gym.agents")
    if spec is None or not spec.submodule_search_locations:
        raise ValueError("cfr_gym.agents is not installed: the shipped policies cannot be found")
    return Path(next(iter(spec.submodule_search_locations))) / "shipped"


SHIPPED_FILES = ("manifest.json", "policy.npz", "MODEL_CARD.md")
POLICY_FILES = ("manifest.json", "policy.npz")
FAMILY_FILE = "family.json"
FAMILY_FORMAT = "cfr-gym-policy-family"
SEED_SEPARATOR = "@"


@dataclass(frozen=True)
class ShippedFamily:
    """One shipped agent: the policies of its training seeds, one of them the default.

    A family folder holds ``MODEL_CARD.md``, ``family.json`` (``format``, ``default_seed``, and
    ``seeds``: training seed -> sub-folder) and one policy folder per seed. A folder with a
    ``manifest.json`` and no ``family.json`` is a family of one seed (its manifest's training seed).
    """

    name: str
    folder: Path
    seeds: dict[int, Path]
    default_seed: int

    @property
    def default_folder(self) -> Path:
        """The policy folder of the default seed."""
        return self.seeds[self.default_seed]


def _training_seed(manifest_file: Path) -> int:
    try:
        seed = json.loads(manifest_file.read_text()).get("training", {}).get("seed", 0)
    except (OSError, ValueError, AttributeError):
        return 0
    return int(seed) if isinstance(seed, int) and not isinstance(seed, bool) else 0


def read_family(path: Path) -> ShippedFamily:
    """The family in shipped folder ``path``; ``ValueError`` naming what is missing or malformed."""
    if not (path / "MODEL_CARD.md").is_file():
        raise ValueError(f"shipped policy {path.name!r} in {path} lacks MODEL_CARD.md: the installation is incomplete")
    family_file = path / FAMILY_FILE
    if not family_file.is_file():
        missing = [name for name in POLICY_FILES if not (path / name).is_file()]
        if missing:
            raise ValueError(f"shipped policy {path.name!r} in {path} lacks {missing}: the installation is incomplete")
        seed = _training_seed(path / "manifest.json")
        return ShippedFamily(path.name, path, {seed: path}, seed)
    try:
        data = json.loads(family_file.read_text())
        seeds = {int(seed): path / str(sub) for seed, sub in dict(data["seeds"]).items()}
        default = int(data["default_seed"])
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"{family_file}: not a {FAMILY_FORMAT} file ({exc})") from None
    if data.get("format") != FAMILY_FORMAT or not seeds or default not in seeds:
        raise ValueError(
            f"{family_file}: needs format {FAMILY_FORMAT!r}, a non-empty 'seeds' map and a default_seed among them"
        )
    for seed, folder in seeds.items():
        if folder.resolve().parent != path.resolve():
            raise ValueError(f"{family_file}: seed {seed}'s folder must be a sub-folder of {path}, got {folder}")
        missing = [name for name in POLICY_FILES if not (folder / name).is_file()]
        if missing:
            raise ValueError(
                f"shipped policy {path.name!r}, seed {seed}: {folder} lacks {missing}: the installation is incomplete"
            )
    return ShippedFamily(path.name, path, dict(sorted(seeds.items())), default)


def shipped_families() -> dict[str, ShippedFamily]:
    """Name -> every shipped agent with all its training seeds.

    A shipped folder that lacks a file (an install that dropped package data) raises ``ValueError``
    naming it: a shipped policy or seed is never silently left out.
    """
    folder = shipped_dir()
    if not folder.is_dir():
        raise ValueError(f"the shipped policies' folder {folder} is missing: the installation is incomplete")
    return {
        path.name: read_family(path)
        for path in sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(("_", ".")))
    }


def shipped_policies() -> dict[str, Path]:
    """Name -> policy folder of the default seed of every shipped agent (see :func:`shipped_families`)."""
    return {name: family.default_folder for name, family in shipped_families().items()}


def split_seed(name: str) -> tuple[str, int | None]:
    """``"ppo_parking@2"`` -> ``("ppo_parking", 2)``; ``"ppo_parking"`` -> ``("ppo_parking", None)``."""
    if SEED_SEPARATOR not in name:
        return name, None
    family, seed = name.rsplit(SEED_SEPARATOR, 1)
    if not seed.isdigit():
        raise ValueError(f"policy {name!r}: a training seed after {SEED_SEPARATOR!r} must be a number, got {seed!r}")
    return family, int(seed)


def shipped_family_and_seed(name: str, noun: str = "policy") -> tuple[Any, int | None]:
    """The shipped family of ``name`` or ``name@seed`` and the seed (None without one).

    ``ValueError`` naming ``name`` and the shipped ones (or the family's seeds), the thing called ``noun``.
    """
    family_name, seed = split_seed(name)
    families = shipped_families()
    if family_name not in families:
        shipped = sorted(families) if noun == "policy" else ", ".join(sorted(families))
        raise ValueError(f"no shipped {noun} {family_name!r}; shipped: {shipped}")
    family = families[family_name]
    if seed is not None and seed not in family.seeds:
        raise ValueError(f"shipped {noun} {family_name!r} has no training seed {seed}; seeds: {sorted(family.seeds)}")
    return family, seed


def shipped_folder(name: str) -> Path:
    """The policy folder of ``name`` (a shipped agent: its default seed) or ``name@seed`` (that seed)."""
    family, seed = shipped_family_and_seed(name)
    return family.default_folder if seed is None else family.seeds[seed]


def shipped_loader(name: str) -> Callable[[Any], ArrayPolicy]:
    """A factory ``env -> policy`` for shipped policy ``name`` or ``name@seed``."""
    folder = shipped_folder(name)
    return lambda env: load_policy(folder, env)
