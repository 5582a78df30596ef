"""SB3 model files handed over by someone else, loaded without running anything they hold.

An SB3 ``.zip`` stores its spaces, schedules and classes as pickles inside its ``data`` entry, and
``vecnormalize.pkl`` is a pickle: loading either the usual way (``PPO.load``, ``pickle.load``,
``VecNormalize.load``) runs whatever code the file's author put there. cfr-gym loads them another
way by default:

* every pickle goes through :class:`RestrictedUnpickler`, which resolves only the names in
  :data:`ALLOWED_GLOBALS` and a few families of classes (SB3 policies and feature extractors, the
  running statistics, Gymnasium spaces, PyTorch activations and optimisers), so nothing a file
  names can be called unless it is one of them; anything else is refused, naming the file, the
  entry and the name;
* the schedules, the action noise, the buffers' classes and the train frequency, which only
  training needs, are never unpickled: :func:`sb3_custom_objects` hands SB3 plain stand-ins for
  them (``custom_objects``), and the replay buffer is built with one slot;
* the weights are read by ``torch.load(weights_only=True)`` (SB3 >= 2.9 does so itself);
* sizes are bounded before anything is read (:data:`MAX_MODEL_BYTES`, :data:`MAX_DATA_BYTES`,
  :data:`MAX_STATISTICS_BYTES`, :data:`MAX_NET_WIDTH`), and the statistics are checked
  (:func:`check_statistics`): finite means, finite variances >= 0, ``clip_obs`` > 0,
  ``epsilon`` >= 0, shapes that fit the model.

Full unpickling, which an SB3 model with a custom class of its own needs, is an explicit opt-in
(``allow_pickle=True``, ``--allow-pickle`` on the command line), announced by
:func:`warn_full_unpickling`.
"""

from __future__ import annotations

import base64
import binascii
import copy
import importlib
import io
import json
import math
import pickle
import sys
import zipfile
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

#: an SB3 zip's size on disk and unpacked [bytes]; the shipped ones are under 1 MiB
MAX_MODEL_BYTES = 256 * 2**20
#: the zip's ``data`` entry (JSON with the pickled fields) [bytes]
MAX_DATA_BYTES = 16 * 2**20
#: entries of an SB3 zip (it writes six)
MAX_MODEL_ENTRIES = 32
#: a ``vecnormalize.pkl`` [bytes]; the shipped ones are under 4 KiB
MAX_STATISTICS_BYTES = 16 * 2**20
#: hidden units per layer and layers of a policy network built from a zip's ``net_arch``
MAX_NET_WIDTH = 4096
MAX_NET_DEPTH = 16
#: SB3 fields only training uses: never unpickled, replaced by these stand-ins
TRAINING_ONLY = {
    "lr_schedule": lambda _progress: 0.0,
    "learning_rate": 0.0,
    "clip_range": 0.0,
    "clip_range_vf": None,
    "exploration_schedule": lambda _progress: 0.0,
    "action_noise": None,
    "rollout_buffer_class": None,
    "replay_buffer_class": None,
    "replay_buffer_kwargs": {},
    "train_freq": 1,
    "env": None,
    "ep_info_buffer": None,
    "ep_success_buffer": None,
    "_last_obs": None,
    "_last_original_obs": None,
    "_last_episode_starts": None,
}
#: plain fields set for acting only: a one-slot replay buffer (its contents are not in the zip anyway)
ACTING_OVERRIDES = {"buffer_size": 1}

#: names a handed-over pickle may resolve: NumPy arrays, dtypes, scalars and random generators,
#: Gymnasium spaces, containers
ALLOWED_GLOBALS = frozenset(
    {
        ("numpy", "dtype"),
        ("numpy", "ndarray"),
        ("numpy", "float32"),
        ("numpy", "float64"),
        ("numpy", "int64"),
        ("numpy", "bool_"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "scalar"),
        ("numpy._core.numeric", "_frombuffer"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy.core.numeric", "_frombuffer"),
        ("numpy.random._pickle", "__generator_ctor"),
        ("numpy.random._pickle", "__bit_generator_ctor"),
        ("numpy.random._pickle", "__randomstate_ctor"),
        ("numpy.random._pcg64", "PCG64"),
        ("numpy.random._mt19937", "MT19937"),
        ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
        ("numpy.random.bit_generator", "SeedSequence"),
        ("gymnasium.spaces.box", "Box"),
        ("gymnasium.spaces.dict", "Dict"),
        ("gymnasium.spaces.discrete", "Discrete"),
        ("gymnasium.spaces.multi_discrete", "MultiDiscrete"),
        ("gymnasium.spaces.multi_binary", "MultiBinary"),
        ("gymnasium.spaces.tuple", "Tuple"),
        ("collections", "OrderedDict"),
        ("builtins", "set"),
        ("builtins", "frozenset"),
        ("builtins", "slice"),
        ("stable_baselines3.common.running_mean_std", "RunningMeanStd"),
        ("stable_baselines3.common.vec_env.vec_normalize", "VecNormalize"),
        ("torch.nn.modules.activation", "ReLU"),
        ("torch.nn.modules.activation", "Tanh"),
        ("torch.nn.modules.activation", "ELU"),
        ("torch.nn.modules.activation", "LeakyReLU"),
        ("torch.nn.modules.activation", "SiLU"),
        ("torch.nn.modules.activation", "GELU"),
        ("torch.optim.adam", "Adam"),
        ("torch.optim.adamw", "AdamW"),
        ("torch.optim.rmsprop", "RMSprop"),
        ("torch.optim.sgd", "SGD"),
        ("stable_baselines3.common.sb2_compat.rmsprop_tf_like", "RMSpropTFLike"),
    }
)
#: packages whose policy and feature-extractor classes (and only those) a pickle may name
POLICY_PACKAGES = ("stable_baselines3", "sb3_contrib")
ALLOW_PICKLE_HINT = (
    "if you trust the file's author, load it with full unpickling: --allow-pickle (allow_pickle=True in Python)"
)


class UnsafePickleError(ValueError):
    """A handed-over pickle names something cfr-gym does not load without ``allow_pickle``."""


def _is_policy_class(module: str, name: str) -> bool:
    """Whether ``module.name`` is an SB3 (or sb3-contrib) policy or feature-extractor class."""
    if module.split(".", 1)[0] not in POLICY_PACKAGES:
        return False
    from stable_baselines3.common.policies import BasePolicy
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    try:
        obj = getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError):
        return False
    return isinstance(obj, type) and issubclass(obj, BasePolicy | BaseFeaturesExtractor)


class RestrictedUnpickler(pickle.Unpickler):
    """A pickle reader that resolves only :data:`ALLOWED_GLOBALS` and SB3's policy classes.

    A pickle runs code only through the names it resolves (``find_class``): refusing every other
    name refuses ``os.system``, ``builtins.eval``, ``subprocess.Popen`` and everything alike.
    """

    def __init__(self, file: Any, source: str) -> None:
        super().__init__(file)
        self.source = source

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in ALLOWED_GLOBALS or _is_policy_class(module, name):
            return super().find_class(module, name)
        raise UnsafePickleError(
            f"{self.source} names {module}.{name}, which cfr-gym does not load from a file it did not make: "
            f"loading it could run code; {ALLOW_PICKLE_HINT}"
        )


def restricted_loads(data: bytes, source: str) -> Any:
    """Unpickle ``data`` with :class:`RestrictedUnpickler`; any failure a ``ValueError`` naming ``source``."""
    try:
        return RestrictedUnpickler(io.BytesIO(data), source).load()
    except UnsafePickleError:
        raise
    except Exception as exc:  # a malformed pickle: one line naming the file
        raise ValueError(f"{source}: not a readable pickle ({type(exc).__name__}: {exc})") from None


def warn_full_unpickling(path: str | Path) -> None:
    """One line on stderr: ``path`` (and the statistics beside it) will be unpickled in full."""
    print(
        f"cfr-gym: warning: --allow-pickle: {path} and its vecnormalize.pkl are unpickled in full, "
        "which runs any code they hold; use it only for files whose author you trust",
        file=sys.stderr,
    )


def _check_zip(path: Path) -> zipfile.ZipFile:
    """The opened SB3 zip at ``path`` after its bounds are checked (size on disk, entries, unpacked size)."""
    size = path.stat().st_size
    if size > MAX_MODEL_BYTES:
        raise ValueError(f"{path}: {size} bytes, more than the {MAX_MODEL_BYTES} an SB3 model file may have")
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{path}: not an SB3 model file ({exc})") from None
    entries = archive.infolist()
    unpacked = sum(info.file_size for info in entries)
    if len(entries) > MAX_MODEL_ENTRIES or unpacked > MAX_MODEL_BYTES:
        archive.close()
        raise ValueError(
            f"{path}: {len(entries)} entries, {unpacked} bytes unpacked; an SB3 model file may have at most "
            f"{MAX_MODEL_ENTRIES} entries and {MAX_MODEL_BYTES} bytes"
        )
    return archive


def read_model_data(path: str | Path) -> dict[str, Any]:
    """The JSON of an SB3 zip's ``data`` entry, as stored (pickled fields still base64 text), bounds checked."""
    file = Path(path)
    with _check_zip(file) as archive:
        try:
            info = archive.getinfo("data")
        except KeyError:
            raise ValueError(f"{file}: not an SB3 model file (it has no 'data' entry)") from None
        if info.file_size > MAX_DATA_BYTES:
            raise ValueError(f"{file}: its 'data' entry has {info.file_size} bytes, more than {MAX_DATA_BYTES}")
        try:
            data = json.loads(archive.read(info))
        except (ValueError, zipfile.BadZipFile, OSError) as exc:
            raise ValueError(f"{file}: its 'data' entry cannot be read ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{file}: its 'data' entry must hold a JSON object")
    return data


def _unpickle_field(file: Path, key: str, item: dict[str, Any]) -> Any:
    try:
        raw = base64.b64decode(item[":serialized:"].encode(), validate=True)
    except (binascii.Error, AttributeError, TypeError) as exc:
        raise ValueError(f"{file}: field {key!r} is not base64 text ({exc})") from None
    return restricted_loads(raw, f"{file}: field {key!r}")


def _check_net_arch(file: Path, policy_kwargs: Any) -> None:
    """Refuse a ``net_arch`` wider than :data:`MAX_NET_WIDTH` or deeper than :data:`MAX_NET_DEPTH`."""
    arch = policy_kwargs.get("net_arch") if isinstance(policy_kwargs, dict) else None
    layers = list(arch.values()) if isinstance(arch, dict) else [arch] if arch is not None else []
    for layer in layers:
        sizes = layer if isinstance(layer, list) else [layer]
        if len(sizes) > MAX_NET_DEPTH or any(
            isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_NET_WIDTH for n in sizes
        ):
            raise ValueError(
                f"{file}: field 'policy_kwargs' net_arch {arch!r}: at most {MAX_NET_DEPTH} layers of 1 to "
                f"{MAX_NET_WIDTH} units each"
            )


def sb3_custom_objects(path: str | Path) -> dict[str, Any]:
    """What to hand ``Algorithm.load(custom_objects=...)`` so that it unpickles nothing itself.

    Every pickled field of the zip is either a :data:`TRAINING_ONLY` field (replaced by its
    stand-in) or read here by :class:`RestrictedUnpickler` (the spaces, the policy class, the
    ``policy_kwargs``); :data:`ACTING_OVERRIDES` are set. Raises ``ValueError`` naming the file and
    field for anything refused.
    """
    file = Path(path)
    data = read_model_data(file)
    objects: dict[str, Any] = {}
    for key, item in data.items():
        if key in TRAINING_ONLY:
            objects[key] = copy.copy(TRAINING_ONLY[key])
        elif isinstance(item, dict) and ":serialized:" in item:
            objects[key] = _unpickle_field(file, key, item)
    for key, value in ACTING_OVERRIDES.items():
        if key in data:
            objects[key] = value
    _check_net_arch(file, objects.get("policy_kwargs", data.get("policy_kwargs")))
    return objects


def model_observation_space(path: str | Path, allow_pickle: bool = False) -> Any:
    """The observation space stored in the SB3 zip at ``path`` (read without running anything by default)."""
    file = Path(path)
    if allow_pickle:
        from stable_baselines3.common.save_util import load_from_zip_file

        data, _, _ = load_from_zip_file(str(file), device="cpu", load_data=True)
        return (data or {}).get("observation_space")
    item = read_model_data(file).get("observation_space")
    if not isinstance(item, dict) or ":serialized:" not in item:
        raise ValueError(f"{file}: not an SB3 model file (it stores no observation_space)")
    return _unpickle_field(file, "observation_space", item)


def check_parameters(model: Any, path: str | Path) -> None:
    """Refuse a model whose network holds a NaN or infinite weight, naming the file and the tensor."""
    for name, tensor in model.policy.state_dict().items():
        if tensor.is_floating_point() and not bool(tensor.isfinite().all()):
            raise ValueError(f"{path}: weight {name!r} holds NaN or infinite values")


def load_statistics(path: str | Path, allow_pickle: bool = False) -> Any:
    """A ``VecNormalize`` (without its env) from ``vecnormalize.pkl`` at ``path``, bounded and restricted.

    With ``allow_pickle`` it is read by ``pickle.load`` (SB3's own way, which runs any code the
    file holds). Either way :func:`check_statistics` checks what it holds.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    file = Path(path)
    size = file.stat().st_size
    if size > MAX_STATISTICS_BYTES:
        raise ValueError(f"{file}: {size} bytes, more than the {MAX_STATISTICS_BYTES} a vecnormalize.pkl may have")
    raw = file.read_bytes()
    statistics = pickle.loads(raw) if allow_pickle else restricted_loads(raw, str(file))
    if not isinstance(statistics, VecNormalize):
        raise ValueError(f"{file}: holds a {type(statistics).__name__}, not SB3's VecNormalize statistics")
    check_statistics(statistics, file)
    statistics.training = False
    return statistics


def _finite_number(value: Any) -> TypeGuard[int | float | np.floating | np.integer]:
    return (
        isinstance(value, int | float | np.floating | np.integer)
        and not isinstance(value, bool)
        and (math.isfinite(float(value)))
    )


def check_statistics(statistics: Any, file: Path, space: Any = None) -> None:
    """Refuse statistics that cannot normalise: each field named with what it must be.

    ``clip_obs`` a finite number > 0 [observation units after normalising], ``epsilon`` finite
    >= 0, every mean finite, every variance finite and >= 0 (and ``var + epsilon`` > 0), shapes
    equal to ``space``'s (the model's observation space) when it is given.
    """
    clip = getattr(statistics, "clip_obs", None)
    if not _finite_number(clip) or clip <= 0:
        raise ValueError(f"{file}: field 'clip_obs' must be a finite number > 0, got {clip!r}")
    epsilon = getattr(statistics, "epsilon", None)
    if not _finite_number(epsilon) or epsilon < 0:
        raise ValueError(f"{file}: field 'epsilon' must be a finite number >= 0, got {epsilon!r}")
    if not getattr(statistics, "norm_obs", False):
        return
    rms = getattr(statistics, "obs_rms", None)
    parts = rms.items() if isinstance(rms, dict) else [(None, rms)]
    for key, part in parts:
        where = "obs_rms" if key is None else f"obs_rms[{key!r}]"
        mean = np.asarray(getattr(part, "mean", None))
        var = np.asarray(getattr(part, "var", None))
        if mean.dtype.kind != "f" or not np.isfinite(mean).all():
            raise ValueError(f"{file}: field '{where}.mean' must hold finite numbers")
        if var.dtype.kind != "f" or var.shape != mean.shape or not np.isfinite(var).all() or (var < 0).any():
            raise ValueError(f"{file}: field '{where}.var' must hold finite numbers >= 0, one per mean")
        if ((var + epsilon) <= 0).any():
            raise ValueError(f"{file}: field '{where}.var' is 0 where epsilon is 0: the normalisation divides by 0")
        expected = None
        if space is not None:
            expected = getattr(space, "spaces", {}).get(key) if key is not None else space
        if expected is not None and tuple(mean.shape) != tuple(expected.shape):
            raise ValueError(
                f"{file}: field '{where}.mean' has shape {mean.shape}, the model's observations {expected.shape}: "
                "these statistics belong to another model"
            )
