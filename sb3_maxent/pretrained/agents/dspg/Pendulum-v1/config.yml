Pendulum-v1:
  learning_rate: 0.001
  max_grad_norm: 3.0
  n_action_samples: 4
  n_timesteps: 15000
  policy: MlpPolicy
  policy_kwargs:
    net_arch: [64, 64]
