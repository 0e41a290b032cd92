ReacherBulletEnv-v0:
  batch_size: 256
  buffer_size: 300000
  ent_coef: auto
  entropy: shannon
  gamma: 0.98
  gradient_steps: 8
  learning_rate: 0.00073
  learning_starts: 1000
  n_timesteps: 20000
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [64, 64]
  replay_buffer_class: ReplayBuffer
  replay_buffer_kwargs: {}
  tau: 0.02
  train_freq: 8
  use_sde: false
