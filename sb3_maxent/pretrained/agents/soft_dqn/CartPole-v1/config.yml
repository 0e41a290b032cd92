CartPole-v1:
  batch_size: 64
  buffer_size: 100000
  ent_coef: exp_1_0.01_0.5
  gamma: 0.99
  gradient_steps: 128
  learning_rate: 0.0023
  learning_starts: 1000
  n_timesteps: 50000.0
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [256, 256]
  target_update_interval: 128
  train_freq: 256
