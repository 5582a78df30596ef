"""cfr-gym: Gymnasium environments for a compliant-framed wheeled modular mobile robot.

``import cfr_gym`` registers the environment ids; ``gym.make("cfr_gym:CFRParking-v1")`` does the
same without the import (as SubprocVecEnv workers need). A task of one's own joins with
:func:`register_task` (docs/architecture.md, "Add a task").
"""

from cfr_gym.envs.registration import register_envs, register_task
from cfr_gym.tasks import TaskSpec

__version__ = "0.1.0"

register_envs()

__all__ = ["TaskSpec", "__version__", "register_envs", "register_task"]
