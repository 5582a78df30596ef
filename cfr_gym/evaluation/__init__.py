"""Evaluation: scenario suites, one episode runner for every policy, metrics, the benchmark and its plots."""

from cfr_gym.evaluation.metrics import aggregate
from cfr_gym.evaluation.runner import EpisodeRecord, Policy, run_episode
from cfr_gym.evaluation.scenarios import Scenario, load_scenarios, scenario_from_dict, suite

__all__ = [
    "EpisodeRecord",
    "Policy",
    "Scenario",
    "aggregate",
    "load_scenarios",
    "run_episode",
    "scenario_from_dict",
    "suite",
]
