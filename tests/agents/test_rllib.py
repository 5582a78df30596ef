"""RLlib's PPO trains on cfr-gym's envs, on the package's own batched vector env or on RLlib's vectorisation.

``ray[rllib]`` pins its own Gymnasium (1.2.2 for Ray 2.61), so it lives in an environment of its own
(``pip install "cfr-gym[rllib]"``); where it is absent these tests skip."""

from __future__ import annotations

import pytest

# ImportError too: an RLlib without its tune dependencies (pyarrow) fails inside its own import
rllib = pytest.importorskip(
    "ray.rllib", reason='RLlib is not installed (pip install "cfr-gym[rllib]")', exc_type=ImportError
)
ray = pytest.importorskip("ray")
from cfr_gym.agents.rllib import ppo_config, sampling_rate  # noqa: E402
from cfr_gym.tasks.parking.env import CFRParkingVectorEnv  # noqa: E402


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def tiny(native: bool, env_id: str = "CFRParking-v1"):
    """Eight robots, 512 steps an iteration, one pass of four minibatches, a 32-32 network."""
    config = ppo_config(env_id, num_envs=8, native=native, train_batch_size=512, minibatch_size=128, num_epochs=1,
                        hidden=(32, 32))  # fmt: skip
    return config.build_algo()


def test_ppo_trains_on_the_native_batched_env_for_two_iterations(local_ray):
    algo = tiny(native=True)
    try:
        env = algo.env_runner.env.unwrapped
        assert isinstance(env, CFRParkingVectorEnv) and env.num_envs == 8  # the package's own, not RLlib's
        before = [p.detach().clone() for p in algo.get_module().parameters()]
        for iteration in (1, 2):
            result = algo.train()
            assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 512 * iteration
        after = list(algo.get_module().parameters())
        assert any(not (a == b).all() for a, b in zip(after, before, strict=True))  # the policy learned
        assert sampling_rate(algo, 512) > 0
    finally:
        algo.stop()


def test_rllib_can_vectorise_the_single_env_itself_and_path_following_trains_too(local_ray):
    algo = tiny(native=False, env_id="CFRPathFollow-v1")
    try:
        env = algo.env_runner.env.unwrapped
        assert type(env).__name__ == "SyncVectorEnv" and env.num_envs == 8
        assert algo.train()["env_runners"]["num_env_steps_sampled_lifetime"] >= 512
    finally:
        algo.stop()


def test_an_env_rllib_cannot_train_here_is_refused():
    with pytest.raises(ValueError, match="for RLlib"):
        ppo_config("CFRParkingGoal-v1")
    with pytest.raises(ValueError, match="num_envs must be >= 1"):
        ppo_config(num_envs=0)
