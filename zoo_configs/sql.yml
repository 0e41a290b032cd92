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
