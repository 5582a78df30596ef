"""The env ids are versioned with the physics: an older id is refused naming this release's."""

import json

import gymnasium as gym
import pytest

import cfr_gym  # noqa: F401  (registers the ids)
from cfr_gym.evaluation.array_policy import shipped_folder
from cfr_gym.evaluation.scenarios import scenario_from_dict
from cfr_gym.tasks import ID_VERSIONS, all_env_ids, current_env_id, task_of


def test_every_id_carries_the_current_version():
    assert all(env_id.endswith(f"-v{max(ID_VERSIONS)}") for env_id in all_env_ids())


@pytest.mark.parametrize("old, new", [("CFRParking-v0", "CFRParking-v1"), ("CFRPathFollow-v0", "CFRPathFollow-v1"),
                                      ("CFRParkingGoal-v0", "CFRParkingGoal-v1")])  # fmt: skip
def test_gymnasium_refuses_the_old_id_naming_the_new(old, new):
    with pytest.raises(gym.error.DeprecatedEnv, match=new):
        gym.make(old)
    assert current_env_id(old) == new


def test_cfr_gyms_own_inputs_refuse_the_old_id_with_the_physics_of_each():
    with pytest.raises(ValueError, match=r"'CFRParking-v0' is an older version of 'CFRParking-v1'.*physics v3"):
        task_of("CFRParking-v0")
    scenario = {
        "name": "s",
        "env": "CFRParking-v0",
        "env_kwargs": {},
        "start_pose": None,
        "max_seconds": None,
        "seed": 0,
    }
    with pytest.raises(ValueError, match=r"field 'env'.*older version of 'CFRParking-v1'"):
        scenario_from_dict(scenario)
    with pytest.raises(ValueError, match="unknown env id 'CFRParking-v7x'"):
        task_of("CFRParking-v7x")


def test_a_policy_trained_on_an_older_id_keeps_its_record_and_finds_its_task():
    manifest = json.loads((shipped_folder("ppo_parking@0") / "manifest.json").read_text())
    assert manifest["env"] == "CFRParking-v0"  # trained on physics v2: the record is not rewritten
    assert task_of(manifest["env"], older_versions=True).name == "parking"


def test_a_family_born_in_this_release_has_no_older_id_to_point_back_to():
    with pytest.raises(
        ValueError, match=r"there is no 'CFRTrajectoryTrack-v0': the CFRTrajectoryTrack ids start at v1"
    ):
        task_of("CFRTrajectoryTrack-v0")
    with pytest.raises(gym.error.Error, match="CFRTrajectoryTrack"):
        gym.make("CFRTrajectoryTrack-v0")
