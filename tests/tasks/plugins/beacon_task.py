"""A task from outside cfr-gym, as a user writes one: drive towards a beacon, scored by distance.

It has a trivial kernel (NumPy, no compile), no suite of the built-in names and no docs edit: the
tests register it with ``cfr_gym.register_task`` and check that every part of the package that
loops over tasks takes it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from cfr_gym.envs.config import check_weights, from_mapping
from cfr_gym.envs.env_base import CFRBaseEnv, CFRBaseVectorEnv, Task, check_num_envs, env_arguments, requested_start
from cfr_gym.envs.observations import ObsEntry, with_action
from cfr_gym.envs.robot_batch import RobotBatch
from cfr_gym.tasks import TaskSpec

BEACON = (1.0, 0.5)  # [m]

ENTRIES = (
    ObsEntry("beacon_x", "beacon ahead of the robot, in its frame", "m", "±20"),
    ObsEntry("beacon_y", "beacon to the robot's left, in its frame", "m", "±20"),
    ObsEntry("speed", "measured speed u", "m/s", "±1.095"),
    ObsEntry("curvature", "measured curvature c", "1/m", "±5.79"),
)


@dataclass(frozen=True)
class BeaconWeights:
    closeness: float = 0.01

    def __post_init__(self) -> None:
        check_weights(self)


class BeaconTask(Task):
    terms = ("closeness",)

    def __init__(self, batch: RobotBatch, weights: BeaconWeights) -> None:
        n = batch.num_envs
        self.batch = batch
        self.weights = weights
        self.layout = with_action(ENTRIES, "beacon", batch.scaling.action_dim)
        self.obs = np.zeros((n, self.layout.size), dtype=np.float32)
        self.reward = np.zeros(n)
        self.success = np.zeros(n, dtype=bool)
        self.failure = np.zeros(n, dtype=bool)
        self.term_values = np.zeros((n, 1))
        self.distance = np.zeros(n)

    def observation_space(self) -> spaces.Space:
        robot = self.batch.robot
        return self.layout.box(
            {
                "beacon_x": (-20.0, 20.0),
                "beacon_y": (-20.0, 20.0),
                "speed": (-robot.max_speed, robot.max_speed),
                "curvature": (-5.79, 5.79),
                "previous_action": (-1.0, 1.0),
            }
        )

    def reset_one(self, index: int, rng: np.random.Generator, options: dict[str, Any]) -> dict[str, Any]:
        pose = requested_start(options)
        if pose is None:
            pose = np.array([0.0, 0.0, rng.uniform(-0.5, 0.5)])
        self.batch.reset_robot(index, pose, rng)
        return {"start_pose": pose}

    def _fill(self, actions: np.ndarray, rows: np.ndarray) -> None:
        sim = self.batch.sim
        x, y, phi = sim.odometry_pose.T
        dx, dy = BEACON[0] - x, BEACON[1] - y
        obs = np.column_stack(
            [np.cos(phi) * dx + np.sin(phi) * dy, -np.sin(phi) * dx + np.cos(phi) * dy,
             sim.measured_speed, sim.measured_curvature, actions]
        ).astype(np.float32)  # fmt: skip
        self.obs[rows] = np.clip(obs[rows], -20.0, 20.0)
        true = sim.true_pose
        self.distance[rows] = np.hypot(BEACON[0] - true[rows, 0], BEACON[1] - true[rows, 1])
        self.term_values[rows, 0] = -self.distance[rows] * self.weights.closeness
        self.reward[rows] = self.term_values[rows, 0]
        self.success[rows] = self.distance[rows] < 0.05

    def evaluate(self, actions: np.ndarray) -> None:
        self._fill(actions, np.ones(self.batch.num_envs, dtype=bool))

    def observe_reset(self, indices: np.ndarray) -> None:
        rows = np.zeros(self.batch.num_envs, dtype=bool)
        rows[indices] = True
        self._fill(np.zeros_like(self.batch.previous_action), rows)
        self.success[indices] = False

    def observations(self) -> np.ndarray:
        return self.obs.copy()

    def step_info(self) -> dict[str, Any]:
        return {"beacon_distance": self.distance.copy()}

    def render_extras(self, index: int) -> dict[str, Any]:
        return {"goal_pose": (*BEACON, 0.0), "goal_radius": 0.05}


def _build(num_envs: int, arguments: dict[str, Any]) -> tuple[RobotBatch, BeaconTask]:
    arguments = dict(arguments)
    weights = from_mapping(BeaconWeights, arguments.pop("reward_weights"), "reward_weights")
    batch = RobotBatch.from_env_arguments(num_envs, arguments)
    return batch, BeaconTask(batch, weights)


class BeaconEnv(CFRBaseEnv):
    """Drive towards a beacon at (1 m, 0.5 m).

    ## Description
    A task from outside the package, registered with ``cfr_gym.register_task``.
    """

    def __init__(
        self,
        render_mode: str | None = None,
        control_hz: int = 20,
        action_mode: str = "motion",
        u_max: float = 0.3,
        observe_true_pose: bool = False,
        robot: Any = None,
        randomisation: Any = None,
        reward_weights: Any = None,
        sim_config: Any = None,
    ) -> None:
        arguments = {
            "reward_weights": reward_weights,
            "control_hz": control_hz,
            "action_mode": action_mode,
            "u_max": u_max,
            "observe_true_pose": observe_true_pose,
            "robot": robot,
            "randomisation": randomisation,
            "sim_config": sim_config,
        }
        super().__init__(*_build(1, arguments), render_mode)


class BeaconVectorEnv(CFRBaseVectorEnv):
    """``num_envs`` beacon robots on one batched simulator."""

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = 40,
        autoreset_mode: Any = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        options = env_arguments(BeaconEnv, kwargs)
        render_mode = options.pop("render_mode")
        batch, task = _build(check_num_envs(num_envs), options)
        super().__init__(num_envs, batch, task, max_episode_steps, render_mode, autoreset_mode)


def beacon_metrics(record: Any) -> dict[str, float]:
    """Final and closest distance to the beacon [m]."""
    distance = record.info["beacon_distance"]
    return {"success": float(record.success), "final_distance": float(distance[-1]), "closest": float(distance.min())}


def beacon_suite() -> list[Any]:
    from cfr_gym.evaluation.scenarios import Scenario

    return [Scenario(f"beacon-{k}", TASK.env_id, {}, (0.0, 0.0, 0.3 * k), 2.0, k) for k in range(2)]


class HeadForBeacon:
    """A reference policy of the task: steer at the beacon, slowly."""

    def __init__(self, env: Any) -> None:
        self.layout = env.unwrapped.observation_layout if hasattr(env, "unwrapped") else env.observation_layout

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        obs = np.atleast_2d(np.asarray(observation, dtype=np.float64))
        bearing = np.arctan2(obs[:, self.layout.index("beacon_y")], obs[:, self.layout.index("beacon_x")])
        action = np.column_stack([np.full(len(obs), 0.5), np.clip(bearing / math.pi * 2.0, -1.0, 1.0)])
        action = action.astype(np.float32)
        return (action[0] if np.asarray(observation).ndim == 1 else action), None


TASK = TaskSpec(
    name="beacon",
    title="Beacon",
    env_id="CFRBeaconTest-v1",
    goal_env_id=None,
    module=__name__,
    env_class="BeaconEnv",
    vector_class="BeaconVectorEnv",
    goal_env_class=None,
    goal_vector_class=None,
    max_episode_steps=40,
    metrics=f"{__name__}:beacon_metrics",
    columns=(("success", "reached", 1.0, "{:.2f}"), ("final_distance", "final [m]", 1.0, "{:.3f}")),
    compact_columns=("success", "final_distance"),
    thesis_policies=("head_for_beacon",),
    render_policy="head_for_beacon",
    soak_runs=(("random", ()), ("head_for_beacon", ())),
    info_keys=(
        ("beacon_distance", "true distance from O to the beacon [m]"),
        ("start_pose", "the episode's start pose (x [m], y [m], phi [rad])"),
    ),
    policies=(("head_for_beacon", f"{__name__}:HeadForBeacon"),),
    suites=(("beacon", f"{__name__}:beacon_suite"),),
    first_version=1,
)


def register() -> TaskSpec:
    """Register the beacon task (idempotent)."""
    import cfr_gym

    return cfr_gym.register_task(TASK)
