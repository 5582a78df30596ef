"""A trained residual agent as one policy: a reference law plus a learned, bounded correction.

An agent trained through :class:`cfr_gym.agents.residual.ResidualPolicyWrapper` acts on the
wrapped env: its action is a correction ``a_residual`` in [-1, 1], and the env receives
``clip(a_base + scale * a_residual, low, high)``, where ``a_base`` is the reference law's action
for the same observation (and, with ``observe_base_action``, the agent sees ``a_base`` appended to
the observation). :class:`ResidualPolicy` is that controller on the plain env, with SB3's
``predict()`` and the policy protocol's ``reset(info)``: the benchmark, ``evaluate`` and the
episode runner run it like any policy, and its actions equal the wrapper's, step for step.

With a fade distance ``d`` [m] (parking), the correction fades out near the goal: the env receives
``clip(a_base + fade * scale * a_residual, low, high)`` with ``fade = min(1, (e / d)^2)`` and ``e``
the distance to the goal the agent sees (the goal-frame x, y of its observation). Inside ``d`` the
reference law's own final approach takes over, so a correction learnt to arrive faster cannot
spoil the stop at the goal (without it, trained corrections overshot the law's 1 cm/s stop:
docs/training.md).

A policy folder (:mod:`cfr_gym.evaluation.array_policy`) whose manifest holds ``residual``
(``{"base": NAME, "scale": s, "observe_base_action": bool}``, and ``"fade_distance": d`` where
set; covered by the manifest's hash) is loaded as one by
:func:`cfr_gym.evaluation.array_policy.load_policy`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: the fields of a manifest's ``residual`` record
RESIDUAL_FIELDS = ("base", "scale", "observe_base_action")
#: its optional field: the distance [m] to the goal inside which the correction fades out
FADE_FIELD = "fade_distance"
#: the largest fade distance [m]: beyond the farthest default start (3 m) the fade would act everywhere
MAX_FADE_DISTANCE = 5.0


def check_fade_distance(value: Any) -> float | None:
    """``value`` as a fade distance in (0, MAX_FADE_DISTANCE] m, None for none, else ``ValueError``."""
    if value is None:
        return None
    number = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if not number or not 0.0 < value <= MAX_FADE_DISTANCE:
        raise ValueError(f"fade_distance must be a number in (0, {MAX_FADE_DISTANCE:g}] m or None, got {value!r}")
    return float(value)


class CorrectionFade:
    """``min(1, (e / d)^2)``: the share of the correction applied at goal distance ``e`` [m] (module doc).

    Args:
        layout: the env's ``observation_layout`` (a parking layout: its ``x``, ``y`` are goal-frame [m]).
        fade_distance: ``d`` [m], or None (the share is always 1).
    """

    def __init__(self, layout: Any, fade_distance: float | None) -> None:
        self.fade_distance = check_fade_distance(fade_distance)
        self._x = self._y = 0
        if self.fade_distance is not None:
            if getattr(layout, "task", None) != "parking":  # only parking's x, y are the goal-frame position
                raise ValueError("fade_distance fades the correction near the parking goal: it needs a parking env "
                                 "(its observation's goal-frame x, y)")  # fmt: skip
            self._x, self._y = layout.index("x"), layout.index("y")

    def __call__(self, observation: Any) -> float:
        if self.fade_distance is None:
            return 1.0
        obs = np.asarray(observation, dtype=np.float64).reshape(-1)
        ratio = math.hypot(obs[self._x], obs[self._y]) / self.fade_distance
        return min(1.0, ratio * ratio)


#: the largest correction scale: the action box [-1, 1] is 2 wide, a larger correction only saturates
MAX_SCALE = 2.0


def check_residual_record(record: Any, where: str, task: str | None) -> dict[str, Any]:
    """``record`` as a residual spec, or ``ValueError`` naming ``where`` and the field.

    ``task``: the task of the policy's env (its base law must serve it), or None to skip that check.
    """
    from cfr_gym.baselines import reference_policies, reference_policy_tasks

    policies, policy_tasks = reference_policies(), reference_policy_tasks()
    if not isinstance(record, dict) or sorted(set(record) - {FADE_FIELD}) != sorted(RESIDUAL_FIELDS):
        raise ValueError(f"{where}: field 'residual' must be an object with exactly {list(RESIDUAL_FIELDS)} "
                         f"(and optionally {FADE_FIELD!r})")  # fmt: skip
    base, scale, observe = record["base"], record["scale"], record["observe_base_action"]
    if not isinstance(base, str) or base not in policies:
        raise ValueError(f"{where}: residual 'base' must name a reference policy, one of {sorted(policies)}")
    if task is not None and policy_tasks.get(base, task) not in (None, task):
        raise ValueError(f"{where}: residual base {base!r} does not serve the policy's task {task!r}")
    number = isinstance(scale, int | float) and not isinstance(scale, bool) and math.isfinite(scale)
    if not number or not 0.0 < scale <= MAX_SCALE:
        raise ValueError(f"{where}: residual 'scale' must be a number in (0, {MAX_SCALE:g}], got {scale!r}")
    if not isinstance(observe, bool):
        raise ValueError(f"{where}: residual 'observe_base_action' must be true or false, got {observe!r}")
    checked = {"base": base, "scale": float(scale), "observe_base_action": observe}
    if FADE_FIELD in record:
        try:
            checked[FADE_FIELD] = check_fade_distance(record[FADE_FIELD])
        except ValueError as exc:
            raise ValueError(f"{where}: residual {exc}") from None
    return checked


class ResidualPolicy:
    """``clip(a_base + fade * scale * actor([obs, a_base]), low, high)`` on ``env``, with SB3's ``predict()``.

    Args:
        env: the env it acts in (the base law is built from it, seeing only what any agent sees).
        actor: the learned correction (anything with ``predict``; an
            :class:`~cfr_gym.evaluation.array_policy.ArrayPolicy` when loaded from a folder).
        base: the reference law's name (``cfr_gym.baselines.reference_policies()``).
        scale: the correction's scale (0, 2].
        observe_base_action: whether the actor sees ``a_base`` after the observation.
        fade_distance: [m] the correction fades out inside this distance of the goal (module doc), None: never.
    """

    def __init__(
        self,
        env: Any,
        actor: Any,
        base: str,
        scale: float,
        observe_base_action: bool,
        fade_distance: float | None = None,
    ) -> None:
        from cfr_gym.baselines import reference_policies

        self.actor = actor
        self.base_name = base
        self.base_policy = reference_policies()[base](env)
        self.scale = float(scale)
        self.observe_base_action = bool(observe_base_action)
        space = env.action_space
        self.action_space = space
        self._low = np.asarray(space.low, dtype=np.float64)
        self._high = np.asarray(space.high, dtype=np.float64)
        self.fade = CorrectionFade(getattr(env.unwrapped, "observation_layout", None), fade_distance)

    def reset(self, info: dict[str, Any]) -> None:
        """The base law restarts with the episode's reset info (as the wrapper's does)."""
        self.base_policy.reset(info)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim != 1:
            raise ValueError(f"a residual policy acts on one env's observation, got shape {obs.shape}")
        first = episode_start is not None and bool(np.asarray(episode_start).reshape(-1)[0])
        starts = np.full(1, first, dtype=bool)
        base, _ = self.base_policy.predict(obs, episode_start=starts, deterministic=True)
        base = np.asarray(base, dtype=np.float32).reshape(self._low.shape)
        seen = np.concatenate([obs, base]) if self.observe_base_action else obs
        residual, _ = self.actor.predict(seen, deterministic=True)
        residual = np.clip(np.asarray(residual, dtype=np.float64).reshape(self._low.shape), -1.0, 1.0)
        action = np.clip(base.astype(np.float64) + self.fade(obs) * self.scale * residual, self._low, self._high)
        return action.astype(np.float32), state
