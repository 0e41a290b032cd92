# MaxEntSAC (sb3_maxent.MaxEntSAC). One key per env id, plus default.
# Values are rl_zoo3's SAC hyperparameters for the same env (not re-tuned here) unless a comment
# says "measured". learning_rate "lin_<v>" is rl_zoo3's linear decay from v to 0.

default:
  n_timesteps: !!float 1e6
  policy: MlpPolicy

# measured: tests/test_learning.py reaches a mean return >= -250 (10 deterministic episodes) within 20k steps
Pendulum-v1:
  n_timesteps: 20000
  policy: MlpPolicy
  learning_rate: !!float 1e-3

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

# PyBullet tasks (pybullet_envs_gymnasium registers them): rl_zoo3's shared SAC settings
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
