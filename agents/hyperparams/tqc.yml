# TQC (sb3-contrib) hyperparameters, rl-baselines3-zoo layout. The goal-conditioned parking recipe
# follows the zoo's TQC + HER section for highway-env's parking-v0 (lr 1e-3, tau 0.05,
# 'future' goals), with batches of 256 (not 512) and a 256-256 network (not 512-512-512: six times the CPU per update
# here) and gamma 0.99: our robot needs about 200 control steps to park, four times the zoo's horizon.
# Episodes are cut at 20 s (400 steps) so that HER sees more episode ends per environment step.
CFRParkingGoal-v1:
  n_envs: 1
  n_timesteps: 60000
  policy: MultiInputPolicy
  normalize: false
  env_kwargs:
    max_episode_steps: 400
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future')"
  learning_rate: 0.001
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.99
  tau: 0.05
  learning_starts: 1500
  policy_kwargs: "dict(net_arch=[256, 256], n_critics=2)"
