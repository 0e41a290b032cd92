LunarLander-v3:
  batch_size: 64
  buffer_size: 100000
  ent_coef: auto
  gamma: 0.99
  gradient_steps: 1
  learning_rate: 0.0005
  learning_starts: 5000
  n_steps: 3
  n_timesteps: 200000.0
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [128, 128]
  tau: 0.005
  train_freq: 1
