env_kwargs:
  path: random
  s_des:
  - 0.05
  - 0.2
  start_lateral: 0.35
n_envs: 1
normalize: true
policy: MlpPolicy
