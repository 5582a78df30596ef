# PPO for forward-only parking from scratch (the thesis's class: u in [0, u_max], no cusps), rl-zoo layout,
# with ppo.yml's fast settings. The speed's Gaussian starts at mean 0.5 (initial_action_mean, a key of
# cfr-gym's own): at PPO's default mean 0 half of the speed samples clip to a stop in [0, 1] and the agent
# never leaves the do-nothing return. The curriculum is a start curriculum as well as a success one
# (reverse curriculum generation): stage 0 starts 0.4-1.0 m behind the goal facing it, where driving
# straight in parks, and the tolerance tightens to the env's own there before the starts widen, stage by
# stage, to the env's own (1-3 m, any bearing, any heading), where a robot facing away must first drive
# a loop away from the goal. With a success curriculum alone (the starts always the env's own) three
# runs parked none of the evaluation starts in 3,788 CPU-s (docs/training.md).
#   cfr-gym train --config ppo_forward.yml --curriculum
CFRParking-v1:
  n_envs: 128
  n_timesteps: 54000000
  policy: MlpPolicy
  normalize: true
  initial_action_mean: [0.5, 0.0]
  # stages: success test (position [m], heading [deg], speed [m/s]) and start region (distance [m], spread:
  # the fraction of the circle behind the goal the bearing and heading are drawn from); the env's own
  # test in the env's own region follows the last
  curriculum:
    window: 200
    threshold: 0.6
    stages:
      - {position: 0.2, heading: 30.0, speed: 0.05, start_distance: [0.4, 1.0], start_spread: 0.1}
      - {position: 0.1, heading: 20.0, speed: 0.02, start_distance: [0.4, 1.0], start_spread: 0.1}
      - {position: 0.05, heading: 15.0, speed: 0.01, start_distance: [0.5, 1.5], start_spread: 0.2}
      - {position: 0.02, heading: 10.0, speed: 0.01, start_distance: [0.5, 1.5], start_spread: 0.2}
      # then the starts widen (with gamma 0.995 instead of 0.999 a run sat at 0 % in this stage for 3.8 M
      # steps; six smaller steps here instead of four did no better: docs/training.md)
      - {position: 0.02, heading: 10.0, speed: 0.01, start_distance: [1.0, 3.0], start_spread: 0.35}
      - {position: 0.02, heading: 10.0, speed: 0.01, start_distance: [1.0, 3.0], start_spread: 0.5}
      - {position: 0.02, heading: 10.0, speed: 0.01, start_distance: [1.0, 3.0], start_spread: 0.7}
      - {position: 0.02, heading: 10.0, speed: 0.01, start_distance: [1.0, 3.0], start_spread: 0.85}
  env_kwargs:
    forward_only: true
    reward_weights: {progress: 0.2, distance: 0.0, goal: 0.2, heading: 0.1, stop: 0.5, success: 100.0, failure: 10.0}
    randomisation: {friction: [0.3, 0.9], plant_mismatch: 0.1, encoder_counts: [200, 1000], odometry_noise: 0.002}
  n_steps: 128
  batch_size: 2048
  n_epochs: 10
  learning_rate: 0.0003
  # a long horizon: a robot facing away drives a loop of about 9 s before it nears the goal
  gamma: 0.999
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"
