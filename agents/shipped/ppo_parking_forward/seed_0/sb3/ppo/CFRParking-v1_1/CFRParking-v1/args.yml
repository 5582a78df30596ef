algo: ppo
env: CFRParking-v1
env_kwargs:
  forward_only: true
  randomisation:
    encoder_counts:
    - 200
    - 1000
    friction:
    - 0.3
    - 0.9
    odometry_noise: 0.002
    plant_mismatch: 0.1
  reward_weights:
    distance: 0.0
    failure: 10.0
    goal: 0.2
    heading: 0.1
    progress: 0.2
    stop: 0.5
    success: 100.0
