# DSPG (sb3_maxent.DSPG). One key per env id, plus default.
# SB3's SAC defaults unless a comment says "measured"; the authors' settings are in docs/modules/dspg.md.

default:
  n_timesteps: !!float 1e6
  policy: MlpPolicy

# measured: seed 0 reached -75 (5 deterministic episodes) at 7.5k steps and held it to 15k;
# tests/test_learning.py::test_learns_pendulum[dspg] asks for >= -250 within 15k steps
Pendulum-v1:
  n_timesteps: 15000
  policy: MlpPolicy
  learning_rate: !!float 1e-3
  n_action_samples: 4
  max_grad_norm: 3.0
  policy_kwargs: {net_arch: [64, 64]}
