# tuned: optuna study 'sac_ere-HalfCheetahBulletEnv-v0-50k-v2', trial #25, mean evaluation return 918.47 after 50000 steps (sb3-maxent export)
HalfCheetahBulletEnv-v0:
  batch_size: 512
  buffer_size: 300000
  ent_coef: 0.01344700787319843
  entropy: shannon
  gamma: 0.9956204649601983
  gradient_steps: 8
  learning_rate: 0.0014928971099358137
  learning_starts: 10000
  n_timesteps: 50000
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [64, 64]
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {eta0: 0.9933776027228924}
  tau: 0.011603868062845964
  train_freq: 8
  use_sde: false
