# PPO hyperparameters for cfr-gym, laid out as in rl-baselines3-zoo: top-level keys are env ids.
# The parking section is the default of `cfr-gym train`: small networks (64-64) at full update intensity (10 epochs, minibatches
# of 2,048), 128 envs on the serial simulator kernel beside a one-thread learner; chosen by measurement
# (docs/training.md). ppo_large.yml keeps the large-network settings.
CFRParking-v1:
  n_envs: 128
  n_timesteps: 36000000
  policy: MlpPolicy
  normalize: true
  env_kwargs:
    reward_weights: {progress: 0.2, distance: 0.0, goal: 0.2, heading: 0.1, stop: 0.5, success: 100.0, failure: 10.0}
    # the robot's spread: friction low enough to slide at the tightest turns, +-10 % plant gains, coarse to fine
    # encoders, wheel radii known to 0.2 % in odometry (the agent senses what the robot senses; at 1 % the
    # odometry drift alone exceeds the 2 cm success tolerance on the true pose: the v1 agent parks 38 %, 100 % nominal)
    randomisation: {friction: [0.3, 0.9], plant_mismatch: 0.1, encoder_counts: [200, 1000], odometry_noise: 0.002}
  n_steps: 128
  batch_size: 2048
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

CFRPathFollow-v1:
  n_envs: 32
  n_timesteps: 4000000
  policy: MlpPolicy
  normalize: true
  env_kwargs:
    path: random
    s_des: [0.05, 0.2]
    start_lateral: 0.35
    randomisation: {friction: [0.3, 0.9], plant_mismatch: 0.1, encoder_counts: [200, 1000], odometry_noise: 0.002}
  n_steps: 256
  batch_size: 2048
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-0.5)"

# Trajectory tracking: a dense tracking reward, learnable at parking's update intensity; random
# references so the agent meets every curvature profile (the benchmark's trajectory suite also runs
# the line, the circle and the figure eight, which it never trained on). 5 M steps: a first run to
# 8 M peaked at 4 M (0.91 of its evaluations tracked) and fell to 0.28 by 8 M (docs/training.md).
CFRTrajectoryTrack-v1:
  n_envs: 128
  n_timesteps: 5000000
  policy: MlpPolicy
  normalize: true
  env_kwargs:
    reference: random
    start_lateral: 0.1
    randomisation: {friction: [0.3, 0.9], plant_mismatch: 0.1, encoder_counts: [200, 1000], odometry_noise: 0.002}
  n_steps: 128
  batch_size: 2048
  n_epochs: 10
  learning_rate: 0.0003
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
