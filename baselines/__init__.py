"""The thesis controllers (and classical peers) as reference policies with SB3's ``predict()``.

Each is built from the env, ``Policy(env, **gains)``, sees only what any agent sees, and outputs
actions in the env's action space.

| name | policy | env |
|---|---|---|
| ``indiveri`` | :class:`IndiveriParking`, (22)-(44) | CFRParking-v1 |
| ``signed_polar_parking`` | :class:`SignedPolarParking`, (78)-(88) | CFRParking-v1 |
| ``aicardi`` | :class:`AicardiParking`, Aicardi et al. 1995 | CFRParking-v1 |
| ``signed_polar`` | :class:`SignedPolarPathFollower`, (46)-(76) | CFRPathFollow-v1 |
| ``pure_pursuit`` | :class:`PurePursuit` | CFRPathFollow-v1 |
| ``stanley`` | :class:`Stanley` | CFRPathFollow-v1 |
| ``dubins_track`` | :class:`DubinsTrack`, plan the Dubins path, track it (forward class) | CFRParking-v1 |
| ``reeds_shepp_track`` | :class:`ReedsSheppTrack`, plan the Reeds-Shepp path, track it (reversing) | CFRParking-v1 |
| ``minimum_time_track`` | :class:`MinimumTimeTrack`, minimum-time plan, tracked in time (forward) | CFRParking-v1 |
| ``minimum_time_track_reversing`` | :class:`MinimumTimeTrackReversing`, the same (reversing) | CFRParking-v1 |
| ``mpc_parking`` | :class:`MPCParking`, nonlinear MPC, CasADi + IPOPT (forward class) | CFRParking-v1 |
| ``mpc_parking_reversing`` | :class:`MPCParking` with ``motion_class="reversing"`` | CFRParking-v1 |
| ``mpc_path`` | :class:`MPCPath`, nonlinear MPC path following | CFRPathFollow-v1 |
| ``zero`` | :class:`ZeroPolicy`, the do-nothing floor | any |

:class:`TrajectoryTracker` (45) tracks a given (u_t(t), c_t(t)). A task may bring reference
policies of its own (``TaskSpec.policies``: trajectory tracking's ``feedforward_tracker`` and
``lyapunov_tracker``); :func:`reference_policies` and :func:`reference_policy_tasks` list them
with these.
"""

from typing import Any

from cfr_gym.baselines.base import BasePolicy, DynamicExtension, EnvFacts, ZeroPolicy, env_facts
from cfr_gym.baselines.classical import AicardiParking, PurePursuit, Stanley
from cfr_gym.baselines.indiveri import IndiveriParking
from cfr_gym.baselines.minimum_time_track import MinimumTimeTrack, MinimumTimeTrackReversing
from cfr_gym.baselines.mpc import MPCParking, MPCParkingReversing, MPCPath
from cfr_gym.baselines.plan_track import DubinsTrack, PlanTrackParking, ReedsSheppTrack
from cfr_gym.baselines.signed_polar import SignedPolarParking, SignedPolarPathFollower
from cfr_gym.baselines.tracking import TrajectoryTracker
from cfr_gym.tasks import TASKS

PARKING_POLICIES = {"indiveri": IndiveriParking, "signed_polar_parking": SignedPolarParking, "aicardi": AicardiParking}
PATH_POLICIES = {"signed_polar": SignedPolarPathFollower, "pure_pursuit": PurePursuit, "stanley": Stanley}
# the strong classical peers (they need the optional extra [plan]: OMPL, CasADi)
PARKING_POLICIES.update(
    {
        "dubins_track": DubinsTrack,
        "reeds_shepp_track": ReedsSheppTrack,
        "minimum_time_track": MinimumTimeTrack,
        "minimum_time_track_reversing": MinimumTimeTrackReversing,
        "mpc_parking": MPCParking,
        "mpc_parking_reversing": MPCParkingReversing,
    }
)
PATH_POLICIES["mpc_path"] = MPCPath

#: the motion class of each parking policy: "forward" (cusp-free, the thesis's condition 2) or
#: "reversing"; the benchmark compares each with the bound of its class
MOTION_CLASS = {
    "indiveri": "forward",
    "aicardi": "reversing",
    "signed_polar_parking": "reversing",
    "dubins_track": "forward",
    "reeds_shepp_track": "reversing",
    "minimum_time_track": "forward",
    "minimum_time_track_reversing": "reversing",
    "mpc_parking": "forward",
    "mpc_parking_reversing": "reversing",
    "zero": "forward",  # u = 0 lies in [0, u_max]
}
POLICIES = {**PARKING_POLICIES, **PATH_POLICIES, "zero": ZeroPolicy}
#: the task (``cfr_gym.tasks``) each policy serves; None: every task
POLICY_TASKS: dict[str, str | None] = {
    **dict.fromkeys(PARKING_POLICIES, "parking"),
    **dict.fromkeys(PATH_POLICIES, "path"),
    "zero": None,
}


def reference_policies() -> dict[str, Any]:
    """Every reference policy by name: :data:`POLICIES` and each registered task's own
    (``TaskSpec.policies``, imported now). A task's policy may not take a name already used."""
    classes: dict[str, Any] = dict(POLICIES)
    for task in TASKS.values():
        for name, cls in task.policy_classes().items():
            if name in classes and classes[name] is not cls:
                raise ValueError(f"task {task.name!r}: its policy name {name!r} is already taken")
            classes[name] = cls
    return classes


def reference_policy_tasks() -> dict[str, str | None]:
    """The task each reference policy serves (None: every task): :data:`POLICY_TASKS` and the tasks' own."""
    served = dict(POLICY_TASKS)
    for task in TASKS.values():
        served.update(dict.fromkeys((name for name, _ in task.policies), task.name))
    return served


__all__ = [
    "MOTION_CLASS",
    "PARKING_POLICIES",
    "PATH_POLICIES",
    "POLICIES",
    "POLICY_TASKS",
    "AicardiParking",
    "BasePolicy",
    "DubinsTrack",
    "DynamicExtension",
    "EnvFacts",
    "IndiveriParking",
    "MPCParking",
    "MPCParkingReversing",
    "MPCPath",
    "MinimumTimeTrack",
    "MinimumTimeTrackReversing",
    "PlanTrackParking",
    "PurePursuit",
    "ReedsSheppTrack",
    "SignedPolarParking",
    "SignedPolarPathFollower",
    "Stanley",
    "TrajectoryTracker",
    "ZeroPolicy",
    "env_facts",
    "reference_policies",
    "reference_policy_tasks",
]
