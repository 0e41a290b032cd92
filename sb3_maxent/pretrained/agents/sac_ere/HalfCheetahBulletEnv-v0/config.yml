HalfCheetahBulletEnv-v0:
  batch_size: 256
  buffer_size: 300000
  ent_coef: auto
  gamma: 0.98
  gradient_steps: 8
  learning_rate: 0.00073
  learning_starts: 10000
  n_timesteps: 100000
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [64, 64]
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {c_min: 5000, eta0: 0.994}
  tau: 0.02
  train_freq: 8
  use_sde: false
