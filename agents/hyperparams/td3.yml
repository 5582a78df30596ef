# TD3 hyperparameters (rl-baselines3-zoo layout); budgets as SAC's.
CFRParking-v1:
  n_envs: 4
  n_timesteps: 200000
  policy: MlpPolicy
  normalize: false
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  learning_starts: 2000
  noise_type: normal
  noise_std: 0.2
  policy_kwargs: "dict(net_arch=[256, 256])"

# HER: learning_starts covers one whole 1,200-step episode of every env (see sac.yml).
CFRParkingGoal-v1:
  n_envs: 1
  n_timesteps: 200000
  policy: MultiInputPolicy
  normalize: false
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future')"
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  learning_starts: 1500
  noise_type: normal
  noise_std: 0.2
  policy_kwargs: "dict(net_arch=[256, 256])"

CFRPathFollow-v1:
  n_envs: 4
  n_timesteps: 200000
  policy: MlpPolicy
  normalize: false
  env_kwargs:
    path: random
    s_des: [0.05, 0.2]
    start_lateral: 0.35
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  learning_starts: 2000
  noise_type: normal
  noise_std: 0.2
  policy_kwargs: "dict(net_arch=[256, 256])"
