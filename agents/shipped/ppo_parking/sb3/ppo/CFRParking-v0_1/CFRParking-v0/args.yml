algo: ppo
env: CFRParking-v0
env_kwargs:
  reward_weights:
    distance: 0.0
    failure: 10.0
    goal: 0.2
    heading: 0.1
    progress: 0.2
    stop: 0.5
    success: 100.0
