"""Constrained training on the traction cost: a Lagrangian on the episode cost (PPO-Lagrangian's scheme).

Every cfr-gym env reports the step's safety cost in ``info["cost"]`` (1.0 for a step in which a
wheel asked more than mu N, see docs/environments.md). Constrained RL maximises the return subject
to ``E[episode cost] <= budget``; the Lagrangian relaxation trains on ``r - lambda * cost`` and
moves the multiplier lambda by dual ascent:

    lambda <- max(0, lambda + learning_rate * (mean episode cost - budget))

so lambda grows while the episodes cost more than the budget and shrinks to 0 when they cost less.

With ``per_step=True`` (:class:`LagrangianCallback`) the constraint is on the rate instead,
``E[cost per step] <= budget`` with the budget a fraction in [0, 1] (0.01: 1 % of the time above
mu N), and the dual step uses the mean cost of every step of the rollout. That is the figure the
benchmark reports ("above mu N" as a share of the episode), and it does not grow with the
episode's length: an episode that runs to its time limit near the goal pays per step, not more
per episode.

    multiplier = LagrangeMultiplier(budget=10.0)
    venv = CostPenaltyVecEnv(make_sb3_vec_env("CFRParking-v1", n_envs=8), multiplier)
    model = PPO("MlpPolicy", venv).learn(200_000, callback=LagrangianCallback(venv))
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from cfr_gym.envs.config import is_real
from cfr_gym.envs.env_base import COST_KEY

#: where the wrapper reports a finished episode's summed cost, beside SB3's ``info["episode"]``
EPISODE_COST_KEY = "episode_cost"


def _number(name: str, value: Any, allow_zero: bool) -> float:
    """``value`` as a finite float, > 0 (or >= 0 with ``allow_zero``), else ``ValueError`` naming it."""
    bound = ">= 0" if allow_zero else "> 0"
    if not is_real(value) or not math.isfinite(float(value)) or float(value) < 0 or (not allow_zero and value == 0):
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return float(value)


class LagrangeMultiplier:
    """The multiplier lambda >= 0 of the cost constraint ``E[episode cost] <= budget``, by dual ascent.

    Args:
        budget: the allowed mean episode cost (summed ``info["cost"]``: steps above mu N; at
            the default 20 Hz a budget of 20 is 1 s above grip per episode), >= 0.
        learning_rate: the dual step per update, > 0 (lambda's change per unit of excess cost).
        initial: lambda at the start, >= 0.

    Attributes:
        value: the current lambda.
        history: ``(mean episode cost, lambda after the update)`` of every update.
    """

    def __init__(self, budget: float, learning_rate: float = 0.05, initial: float = 0.0) -> None:
        self.budget = _number("budget", budget, allow_zero=True)
        self.learning_rate = _number("learning_rate", learning_rate, allow_zero=False)
        self.value = _number("initial", initial, allow_zero=True)
        self.history: list[tuple[float, float]] = []

    def update(self, mean_episode_cost: float) -> float:
        """One dual-ascent step on the observed mean episode cost; returns the new lambda (floored at 0)."""
        cost = _number("mean_episode_cost", mean_episode_cost, allow_zero=True)
        self.value = max(0.0, self.value + self.learning_rate * (cost - self.budget))
        self.history.append((cost, self.value))
        return self.value


class CostPenaltyVecEnv(VecEnvWrapper):
    """An SB3 ``VecEnv`` whose reward is ``r - lambda * info["cost"]``, lambda read at every step.

    Wrap it over the env the monitor counts (``make_sb3_vec_env`` has a ``VecMonitor`` inside), so
    SB3's logged returns stay the task's; put ``VecNormalize`` outside it, so the reward it
    normalises is the one trained on. The infos are passed on; a finished episode's summed cost is
    added as ``info["episode_cost"]`` and kept until :meth:`pop_episode_costs` (the callback's).
    An env whose step info has no ``"cost"`` raises ``ValueError`` (every cfr-gym env has one).

    Args:
        venv: the SB3 ``VecEnv`` (e.g. ``make_sb3_vec_env(...)`` or a ``DummyVecEnv`` of cfr-gym envs).
        multiplier: the :class:`LagrangeMultiplier` whose value weighs the cost.
    """

    def __init__(self, venv: VecEnv, multiplier: LagrangeMultiplier) -> None:
        if not isinstance(multiplier, LagrangeMultiplier):
            raise ValueError(f"multiplier must be a LagrangeMultiplier, got {type(multiplier).__name__}")
        super().__init__(venv)
        self.multiplier = multiplier
        self._running = np.zeros(self.num_envs)
        self._finished: list[float] = []
        self._step_cost_sum = 0.0
        self._step_count = 0

    def reset(self) -> VecEnvObs:
        self._running[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        costs = np.zeros(self.num_envs)
        for i, info in enumerate(infos):
            if COST_KEY not in info:
                raise ValueError(f"sub-env {i}'s step info has no {COST_KEY!r}: CostPenaltyVecEnv needs a cfr-gym env")
            costs[i] = float(info[COST_KEY])
        self._running += costs
        self._step_cost_sum += float(costs.sum())
        self._step_count += self.num_envs
        for done in np.flatnonzero(dones):
            infos[done][EPISODE_COST_KEY] = float(self._running[done])
            self._finished.append(float(self._running[done]))
            self._running[done] = 0.0
        penalised = np.asarray(rewards, dtype=np.float64) - self.multiplier.value * costs
        return obs, penalised.astype(np.asarray(rewards).dtype), dones, infos

    def pop_episode_costs(self) -> list[float]:
        """The summed costs of the episodes finished since the last call."""
        finished, self._finished = self._finished, []
        return finished

    def pop_step_cost_rate(self) -> float | None:
        """The mean cost per step (of every sub-env) since the last call; None if no step ran."""
        if self._step_count == 0:
            return None
        rate = self._step_cost_sum / self._step_count
        self._step_cost_sum, self._step_count = 0.0, 0
        return rate


class LagrangianCallback(BaseCallback):
    """Updates the multiplier of a :class:`CostPenaltyVecEnv` after each rollout, from its finished episodes.

    A rollout in which no episode finished leaves lambda as it is. Logs ``constraint/lambda`` and,
    after an update, ``constraint/episode_cost`` (the mean it used). With ``per_step=True`` the
    update uses the rollout's mean cost per step (the multiplier's budget is then a rate in
    [0, 1]) and logs ``constraint/step_cost``. Meant for on-policy algorithms
    (PPO, A2C), whose rollouts are collected under one lambda: an off-policy replay buffer would
    keep rewards penalised with old multipliers.

    Args:
        penalty_env: the wrapper the model trains on (or one inside the model's env).
        per_step: constrain the mean cost per step (a rate) instead of the mean episode cost.
    """

    def __init__(self, penalty_env: CostPenaltyVecEnv, verbose: int = 0, per_step: bool = False) -> None:
        if not isinstance(penalty_env, CostPenaltyVecEnv):
            raise ValueError(f"penalty_env must be a CostPenaltyVecEnv, got {type(penalty_env).__name__}")
        if per_step and penalty_env.multiplier.budget > 1.0:
            raise ValueError(f"a per-step cost budget is a fraction of the steps in [0, 1], got "
                             f"{penalty_env.multiplier.budget!r}")  # fmt: skip
        super().__init__(verbose)
        self.penalty_env = penalty_env
        self.per_step = per_step

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        costs = self.penalty_env.pop_episode_costs()
        rate = self.penalty_env.pop_step_cost_rate()
        multiplier = self.penalty_env.multiplier
        if self.per_step:
            if rate is not None:
                multiplier.update(rate)
                self.logger.record("constraint/step_cost", rate)
        elif costs:
            mean = float(np.mean(costs))
            multiplier.update(mean)
            self.logger.record("constraint/episode_cost", mean)
        self.logger.record("constraint/lambda", multiplier.value)
