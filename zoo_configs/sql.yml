# SQL (sb3_maxent.SQL). One key per env id, plus default.
# SB3's SAC defaults unless a comment says "measured"; the authors' settings are in docs/modules/sql.md.

default:
  n_timesteps: !!float 1e6
  policy: MlpPolicy

# measured: seed 0 reached -75 (5 deterministic episodes) at 5k steps with ent_coef 0.1 (and with 0.5);
# tests/test_learning.py::test_learns_pendulum[sql] asks for >= -250 within 15k steps
Pendulum-v1:
  n_timesteps: 15000
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  ent_coef: 0.1
  policy_kwargs: {net_arch: [64, 64]}

# PyBullet tasks: the benchmark's settings (benchmarks/suites.py, docs/results/benchmark.md): rl_zoo3's PyBullet
# SAC values with nets [64, 64], no gSDE, 100k steps, and
# alpha 0.1 (SQL does not learn it; 0.1 is what Pendulum-v1 measured); tests/test_zoo_configs.py keeps the two equal.
HalfCheetahBulletEnv-v0: &bullet
  n_timesteps: !!float 1e5
  policy: MlpPolicy
  learning_rate: !!float 7.3e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  train_freq: 8
  gradient_steps: 8
  learning_starts: 10000
  policy_kwargs: {net_arch: [64, 64]}
  ent_coef: 0.1
HopperBulletEnv-v0: *bullet
Walker2DBulletEnv-v0: *bullet
AntBulletEnv-v0: *bullet
