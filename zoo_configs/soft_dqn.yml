# Soft DQN (sb3_maxent.SoftDQN). One key per env id, plus default.
# Starting points from rl_zoo3's DQN values for the same env, with a Boltzmann temperature instead of
# epsilon-greedy. target_update_interval counts env steps, as in SB3's DQN (rl_zoo3's values carry over).
# Values marked "measured" were run by the project; the rest are not tuned.

default:
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  ent_coef: exp_1_0.01_0.5

# measured: tests/test_learning.py reaches >= 475 (10 deterministic episodes) at 30k steps, seed 0
CartPole-v1:
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  learning_rate: !!float 2.3e-3
  batch_size: 64
  buffer_size: 100000
  learning_starts: 1000
  gamma: 0.99
  target_update_interval: 10  # DQN's; with train_freq 256, one update between two training blocks
  train_freq: 256
  gradient_steps: 128
  ent_coef: exp_1_0.01_0.5
  policy_kwargs: {net_arch: [256, 256]}

Acrobot-v1: &classic
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  learning_rate: !!float 6.3e-4
  batch_size: 128
  buffer_size: 50000
  learning_starts: 0
  gamma: 0.99
  target_update_interval: 250
  train_freq: 4
  gradient_steps: -1
  ent_coef: exp_1_0.01_0.5
  policy_kwargs: {net_arch: [256, 256]}

LunarLander-v3:
  <<: *classic

MountainCar-v0:
  n_timesteps: !!float 1.2e5
  policy: MlpPolicy
  learning_rate: !!float 4e-3
  batch_size: 128
  buffer_size: 10000
  learning_starts: 1000
  gamma: 0.98
  target_update_interval: 600  # DQN's (the 300 gradient steps of earlier builds, at 0.5 per env step)
  train_freq: 16
  gradient_steps: 8
  ent_coef: exp_1_0.01_0.5
  policy_kwargs: {net_arch: [256, 256]}

# Atari: rl_zoo3's DQN values for Atari with a constant temperature instead of epsilon-greedy.
# Not measured here (no GPU).
PongNoFrameskip-v4:
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: CnnPolicy
  n_timesteps: !!float 1e7
  buffer_size: 100000
  learning_rate: !!float 1e-4
  batch_size: 32
  learning_starts: 100000
  target_update_interval: 1000
  train_freq: 4
  gradient_steps: 1
  ent_coef: 0.01
