# PPO under the traction constraint (cfr-gym train --cost-budget STEPS), rl-zoo layout: ppo.yml's parking
# section with a small exploration noise (log_std_init -2.3: std 0.10) and learning rate 1e-4, for a run that
# starts from a trained parking policy (--init-from). At ppo.yml's std 0.37 the noisy commands alone drove the
# wheels past mu N: a first constrained run's mean episode cost rose from 8 to 160 steps while its multiplier
# climbed to 498, and it parked nothing (docs/training.md).
#   cfr-gym train --config ppo_constrained.yml --init-from RUN/best_policy --cost-budget 3
CFRParking-v1:
  n_envs: 128
  n_timesteps: 2000000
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
  learning_rate: 0.0001
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.3)"
