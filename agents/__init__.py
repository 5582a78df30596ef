"""Training, shipping and the shipped agents; :mod:`cfr_gym.agents.locate` finds the package data by name."""

from cfr_gym.agents.locate import hyperparams_files, hyperparams_path, shipped_path

__all__ = ["hyperparams_files", "hyperparams_path", "shipped_path"]
