# sac_ere: MaxEntSAC with emphasize-recent-experience replay (Wang & Ross 2019), a preset of
# zoo_configs/maxent_sac.yml. Each entry is the maxent_sac.yml entry of the same env plus ERE with the
# paper's eta0 = 0.994 and c_min = 5000, k counted over periods of 1000 updates (docs/guide/buffers.md).
# Not tuned unless a comment says "tuned".

default:
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {eta0: 0.994, c_min: 5000}

Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  replay_buffer_class: EREReplayBuffer
  # c_min 2500: with 20k steps the window must be able to shrink below the whole buffer
  replay_buffer_kwargs: {eta0: 0.994, c_min: 2500}

# PyBullet tasks: rl_zoo3's shared SAC settings (as in maxent_sac.yml) plus ERE
HalfCheetahBulletEnv-v0: &bullet
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  learning_rate: !!float 7.3e-4
  buffer_size: 300000
  batch_size: 256
  ent_coef: auto
  gamma: 0.98
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  learning_starts: 10000
  use_sde: true
  policy_kwargs: {log_std_init: -3, net_arch: [400, 300], use_expln: true}
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {eta0: 0.994, c_min: 5000}

AntBulletEnv-v0: *bullet
HopperBulletEnv-v0:
  <<: *bullet
  learning_rate: lin_7.3e-4
Walker2DBulletEnv-v0:
  <<: *bullet
  learning_rate: lin_7.3e-4
# rl_zoo3's entry (its PyBullet SAC values, 3e5 steps). The entry tuned earlier with 6 trials of 8000 steps
# (return near 0 after 8000 steps) is retired: it set n_timesteps 8000, far below a budget a user trains for,
# and no study at a real budget has yet shown a tuned entry beating this one (issue 18).
ReacherBulletEnv-v0:
  <<: *bullet
  n_timesteps: !!float 3e5

InvertedPendulumSwingupBulletEnv-v0:
  <<: *bullet
  n_timesteps: !!float 3e5
InvertedDoublePendulumBulletEnv-v0:
  <<: *bullet
  n_timesteps: !!float 5e5

MountainCarContinuous-v0:
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  learning_rate: !!float 3e-4
  buffer_size: 50000
  batch_size: 512
  ent_coef: 0.1
  train_freq: 32
  gradient_steps: 32
  gamma: 0.9999
  tau: 0.01
  learning_starts: 0
  use_sde: true
  policy_kwargs: {log_std_init: -3.67, net_arch: [64, 64], use_expln: true}
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {eta0: 0.994, c_min: 5000}

LunarLanderContinuous-v3:
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  batch_size: 256
  learning_rate: lin_7.3e-4
  buffer_size: 1000000
  ent_coef: auto
  gamma: 0.99
  tau: 0.01
  train_freq: 1
  gradient_steps: 1
  learning_starts: 10000
  policy_kwargs: {net_arch: [400, 300]}
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {eta0: 0.994, c_min: 5000}

BipedalWalker-v3:
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  learning_rate: !!float 7.3e-4
  buffer_size: 300000
  batch_size: 256
  ent_coef: auto
  gamma: 0.98
  tau: 0.02
  train_freq: 64
  gradient_steps: 64
  learning_starts: 10000
  use_sde: true
  policy_kwargs: {log_std_init: -3, net_arch: [400, 300], use_expln: true}
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {eta0: 0.994, c_min: 5000}

HumanoidBulletEnv-v0:
  normalize: {norm_obs: true, norm_reward: false}
  n_timesteps: !!float 2e7
  policy: MlpPolicy
  learning_rate: lin_3e-4
  buffer_size: 1000000
  batch_size: 64
  ent_coef: auto
  train_freq: 1
  gradient_steps: 1
  learning_starts: 1000
  replay_buffer_class: EREReplayBuffer
  replay_buffer_kwargs: {eta0: 0.994, c_min: 5000}
