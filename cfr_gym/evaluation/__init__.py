"""Evaluation: one episode runner for every policy (SB3 models, baselines, a user's own object)."""

from cfr_gym.evaluation.runner import EpisodeRecord, Policy, run_episode

__all__ = ["EpisodeRecord", "Policy", "run_episode"]
