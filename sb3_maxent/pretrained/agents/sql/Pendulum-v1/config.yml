Pendulum-v1:
  ent_coef: 0.1
  learning_rate: 0.001
  n_timesteps: 15000
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [64, 64]
