Acrobot-v1:
  batch_size: 64
  buffer_size: 50000
  ent_coef: auto
  gamma: 0.99
  gradient_steps: 1
  learning_rate: 0.001
  learning_starts: 1000
  n_steps: 3
  n_timesteps: 100000.0
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [64, 64]
  tau: 0.005
  train_freq: 1
