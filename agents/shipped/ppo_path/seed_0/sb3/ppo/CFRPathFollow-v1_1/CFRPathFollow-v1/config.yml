env_kwargs:
  path: random
  randomisation:
    encoder_counts:
    - 200
    - 1000
    friction:
    - 0.3
    - 0.9
    odometry_noise: 0.002
    plant_mismatch: 0.1
  s_des:
  - 0.05
  - 0.2
  start_lateral: 0.35
n_envs: 1
normalize: true
policy: MlpPolicy
