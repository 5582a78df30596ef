# SAC + HER on SBX (cfr-gym train --algo sac --her --jax --config sac_her_jax.yml --curriculum), rl-zoo layout.
# Eight gradient steps every eight env-steps: SBX jits them, and at 256-256 that ran 98 env-steps per CPU-second
# here against SB3's 48 env-steps/s with one update per step (docs/training.md). The curriculum starts near and
# behind the goal at a loose test and widens to the env's own region; HER relabels against the test in force.
# tools/her_curriculum.py runs these settings with its own evaluation (60 s episodes every 10,000 steps):
# 0.12 at best within 100,000 steps.
CFRParkingGoal-v1:
  n_envs: 1
  n_timesteps: 100000
  policy: MultiInputPolicy
  normalize: false
  env_kwargs:
    max_episode_steps: 400
  replay_buffer_class: HerReplayBuffer
  replay_buffer_kwargs: "dict(n_sampled_goal=4, goal_selection_strategy='future')"
  learning_rate: 0.001
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.98
  tau: 0.05
  learning_starts: 1000
  train_freq: 8
  gradient_steps: 8
  policy_kwargs: "dict(net_arch=[256, 256])"
  curriculum:
    window: 30
    threshold: 0.6
    stages:
      - {position: 0.2, heading: 30.0, speed: 0.05, start_distance: [0.3, 0.8], start_spread: 0.1}
      - {position: 0.1, heading: 20.0, speed: 0.02, start_distance: [0.3, 1.0], start_spread: 0.2}
      - {position: 0.05, heading: 15.0, speed: 0.01, start_distance: [0.5, 1.5], start_spread: 0.35}
      - {position: 0.02, heading: 10.0, speed: 0.01, start_distance: [0.5, 2.0], start_spread: 0.5}
      - {position: 0.02, heading: 10.0, speed: 0.01, start_distance: [1.0, 3.0], start_spread: 0.75}
