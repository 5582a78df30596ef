env_kwargs:
  randomisation:
    encoder_counts:
    - 200
    - 1000
    friction:
    - 0.3
    - 0.9
    odometry_noise: 0.002
    plant_mismatch: 0.1
  reference: random
  start_lateral: 0.1
n_envs: 1
normalize: true
policy: MlpPolicy
