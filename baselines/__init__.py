"""The thesis controllers (and classical peers) as reference policies with SB3's ``predict()``.

Each is built from the env, ``Policy(env, **gains)``, sees only what any agent sees, and outputs
actions in the env's action space.

| name | policy | env |
|---|---|---|
| ``indiveri`` | :class:`IndiveriParking`, (22)-(44) | CFRParking-v0 |
| ``signed_polar_parking`` | :class:`SignedPolarParking`, (78)-(88) | CFRParking-v0 |
| ``aicardi`` | :class:`AicardiParking`, Aicardi et al. 1995 | CFRParking-v0 |
| ``signed_polar`` | :class:`SignedPolarPathFollower`, (46)-(76) | CFRPathFollow-v0 |
| ``pure_pursuit`` | :class:`PurePursuit` | CFRPathFollow-v0 |
| ``stanley`` | :class:`Stanley` | CFRPathFollow-v0 |
| ``zero`` | :class:`ZeroPolicy`, the do-nothing floor | any |

:class:`TrajectoryTracker` (45) tracks a given (u_t(t), c_t(t)).
"""

from cfr_gym.baselines.base import BasePolicy, DynamicExtension, EnvFacts, ZeroPolicy, env_facts
from cfr_gym.baselines.classical import AicardiParking, PurePursuit, Stanley
from cfr_gym.baselines.indiveri import IndiveriParking
from cfr_gym.baselines.signed_polar import SignedPolarParking, SignedPolarPathFollower
from cfr_gym.baselines.tracking import TrajectoryTracker

PARKING_POLICIES = {"indiveri": IndiveriParking, "signed_polar_parking": SignedPolarParking, "aicardi": AicardiParking}
PATH_POLICIES = {"signed_polar": SignedPolarPathFollower, "pure_pursuit": PurePursuit, "stanley": Stanley}
POLICIES = {**PARKING_POLICIES, **PATH_POLICIES, "zero": ZeroPolicy}
#: the task (``cfr_gym.tasks``) each policy serves; None: every task
POLICY_TASKS: dict[str, str | None] = {
    **dict.fromkeys(PARKING_POLICIES, "parking"),
    **dict.fromkeys(PATH_POLICIES, "path"),
    "zero": None,
}

__all__ = [
    "PARKING_POLICIES",
    "PATH_POLICIES",
    "POLICIES",
    "POLICY_TASKS",
    "AicardiParking",
    "BasePolicy",
    "DynamicExtension",
    "EnvFacts",
    "IndiveriParking",
    "PurePursuit",
    "SignedPolarParking",
    "SignedPolarPathFollower",
    "Stanley",
    "TrajectoryTracker",
    "ZeroPolicy",
    "env_facts",
]
