# PPO for a residual correction over a reference law (cfr-gym train --residual indiveri --config ppo_residual.yml),
# rl-zoo layout. The envs are single envs in a DummyVecEnv (the law runs per env), so fewer of them than
# ppo.yml's 128; a small exploration noise (log_std_init -2: std 0.14, times the scale 0.3) keeps the first
# rollouts near the law, which the agent starts from. The actor is frozen for the first 100,000 steps while the
# critic learns the law's returns (a first run without that, at learning rate 3e-4, fell from the law's
# 0.56 evaluation success to 0.00 at 200,000 steps); then it learns at 1e-4.
CFRParking-v1:
  n_envs: 16
  n_timesteps: 1000000
  policy: MlpPolicy
  normalize: true
  env_kwargs:
    reward_weights: {progress: 0.2, distance: 0.0, goal: 0.2, heading: 0.1, stop: 0.5, success: 100.0, failure: 10.0}
    randomisation: {friction: [0.3, 0.9], plant_mismatch: 0.1, encoder_counts: [200, 1000], odometry_noise: 0.002}
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  learning_rate: 0.0001
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
