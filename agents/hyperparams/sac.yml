# SAC hyperparameters (rl-baselines3-zoo layout). SAC runs at about 130 steps/s on a 2-core CPU:
# budgets stay small.
CFRParking-v1:
  n_envs: 4
  n_timesteps: 200000
  policy: MlpPolicy
  normalize: false
  learning_rate: 0.0003
  buffer_size: 300000
  batch_size: 256
  gamma: 0.99
  tau: 0.005
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[256, 256])"

# HER relabels finished episodes only: learning_starts must cover one whole episode of every env
# (60 s at 20 Hz = 1,200 steps each). One env and 1,500 steps let a short run reach gradient updates.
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
  tau: 0.005
  learning_starts: 1500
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
  tau: 0.005
  learning_starts: 2000
  policy_kwargs: "dict(net_arch=[256, 256])"
