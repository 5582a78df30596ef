# PPO for forward-only parking from scratch (the thesis's class: u in [0, u_max], no cusps), rl-zoo layout,
# with ppo.yml's fast settings. The speed's Gaussian starts at mean 0.5 (initial_action_mean, a key of
# cfr-gym's own): at PPO's default mean 0 half of the speed samples clip to a stop in [0, 1] and the agent
# never leaves the do-nothing return. The curriculum starts wider than the reversing one and loosens the
# speed test too: with the default stages (speed always 1 cm/s) the first run passed 1 % of its stage-0
# episodes after 5.1 M steps and had learned to stand still (docs/training.md).
#   cfr-gym train --config ppo_forward.yml --curriculum
CFRParking-v1:
  n_envs: 128
  n_timesteps: 54000000
  policy: MlpPolicy
  normalize: true
  initial_action_mean: [0.5, 0.0]
  # (position [m], heading [deg], speed [m/s]) before the env's own 0.02 m, 10 deg, 0.01 m/s
  curriculum:
    stages: [[0.5, 90.0, 0.2], [0.3, 45.0, 0.1], [0.2, 30.0, 0.05], [0.1, 20.0, 0.02], [0.05, 15.0, 0.01]]
  env_kwargs:
    forward_only: true
    reward_weights: {progress: 0.2, distance: 0.0, goal: 0.2, heading: 0.1, stop: 0.5, success: 100.0, failure: 10.0}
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
