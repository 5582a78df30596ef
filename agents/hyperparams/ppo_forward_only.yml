# PPO for forward-only parking (the thesis's class: u in [0, u_max], no cusps), rl-zoo layout: the fine-tuning
# recipe of ppo_finetune.yml, started from a behaviour clone of the Dubins plan-then-track law:
#   python -m cfr_gym.agents.imitate --teacher dubins_track --env CFRParking-v1 \
#       --config agents/hyperparams/ppo_forward_only.yml --steps 200000 --out runs/bc_forward
#   cfr-gym train --env CFRParking-v1 --algo ppo --config agents/hyperparams/ppo_forward_only.yml --init-from runs/bc_forward
CFRParking-v1:
  n_envs: 64
  n_timesteps: 1000000
  policy: MlpPolicy
  normalize: true
  env_kwargs:
    forward_only: true
    reward_weights: {progress: 0.2, distance: 0.0, goal: 0.2, heading: 0.1, stop: 0.5, success: 100.0, failure: 10.0}
    # the robot's spread: friction low enough to slide at the tightest turns, +-10 % plant gains, coarse to fine
    # encoders, wheel radii known to 0.2 % in odometry (the agent senses what the robot senses; at 1 % the
    # odometry drift alone exceeds the 2 cm success tolerance on the true pose: the v1 agent parks 38 %, 100 % nominal)
    randomisation: {friction: [0.3, 0.9], plant_mismatch: 0.1, encoder_counts: [200, 1000], odometry_noise: 0.002}
  n_steps: 256
  batch_size: 8192
  n_epochs: 10
  learning_rate: 0.00003
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[256, 256], log_std_init=-2.3)"

