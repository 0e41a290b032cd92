"""Learning checks: the agent reaches a return threshold on a small task (slow, minutes each)."""

import gymnasium as gym
import pytest
import torch as th
from stable_baselines3.common.callbacks import EvalCallback, StopTrainingOnRewardThreshold
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_maxent import DSPG, SACD, SQL, EREReplayBuffer, MaxEntSAC, PrioritizedEREReplayBuffer
from sb3_maxent.common.precision import bf16_is_fast
from sb3_maxent.zoo.hyperparams import load_hyperparams


@pytest.mark.slow
def test_sacd_solves_cartpole():
    """From zoo_configs/sacd.yml: mean return >= 475 over 10 deterministic episodes within 50k steps.

    Evaluated every 2.5k steps; training stops at the first evaluation that passes (seed 0 passed at
    about 25k steps when the test was written).
    """
    hyperparams = load_hyperparams("sacd", "CartPole-v1")
    budget = hyperparams.pop("n_timesteps")
    assert budget == 50_000
    model = SACD(hyperparams.pop("policy"), "CartPole-v1", seed=0, **hyperparams)
    eval_env = Monitor(gym.make("CartPole-v1"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=475, verbose=0)
    callback = EvalCallback(eval_env, callback_on_new_best=stop, n_eval_episodes=10, eval_freq=2_500, verbose=0)
    model.learn(budget, callback=callback)
    assert callback.best_mean_reward >= 475, (
        f"best mean return {callback.best_mean_reward} after {model.num_timesteps} steps"
    )
    # the model that stopped training is the one that passed: check it again on fresh episodes
    eval_env.reset(seed=123)
    mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    assert mean_return >= 400


@pytest.mark.slow
def test_maxent_sac_solves_pendulum():
    """From zoo_configs/maxent_sac.yml (rl_zoo3's SAC values): mean return >= -250 over 10 deterministic
    episodes within 20k steps, evaluated every 2k steps."""
    from sb3_maxent import MaxEntSAC

    hyperparams = load_hyperparams("maxent_sac", "Pendulum-v1")
    budget = hyperparams.pop("n_timesteps")
    assert budget == 20_000
    model = MaxEntSAC(hyperparams.pop("policy"), "Pendulum-v1", seed=0, **hyperparams)
    eval_env = Monitor(gym.make("Pendulum-v1"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=-250, verbose=0)
    callback = EvalCallback(eval_env, callback_on_new_best=stop, n_eval_episodes=10, eval_freq=2_000, verbose=0)
    model.learn(budget, callback=callback)
    assert callback.best_mean_reward >= -250, f"best mean return {callback.best_mean_reward}"


@pytest.mark.slow
def test_soft_dqn_solves_cartpole():
    """From zoo_configs/soft_dqn.yml: mean return >= 475 over 10 deterministic episodes within 50k steps,
    evaluated every 5k steps (seed 0 passed at 30k steps when the test was written)."""
    from sb3_maxent import SoftDQN

    hyperparams = load_hyperparams("soft_dqn", "CartPole-v1")
    budget = hyperparams.pop("n_timesteps")
    model = SoftDQN(hyperparams.pop("policy"), "CartPole-v1", seed=0, **hyperparams)
    eval_env = Monitor(gym.make("CartPole-v1"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=475, verbose=0)
    callback = EvalCallback(eval_env, callback_on_new_best=stop, n_eval_episodes=10, eval_freq=5_000, verbose=0)
    model.learn(budget, callback=callback)
    assert callback.best_mean_reward >= 475, f"best mean return {callback.best_mean_reward}"


@pytest.mark.slow
def test_maxent_sac_ensemble_solves_pendulum():
    """An ensemble of 3 policies (shared critics, one member per episode) with zoo_configs/maxent_sac.yml:
    mean return >= -250 over 10 deterministic episodes within 20k steps, evaluated every 2k steps with the
    value-based predict rule (seed 0 passed at 4k steps, -148, when the test was written)."""
    from sb3_maxent import MaxEntSAC

    hyperparams = load_hyperparams("maxent_sac", "Pendulum-v1")
    budget = hyperparams.pop("n_timesteps")
    model = MaxEntSAC(hyperparams.pop("policy"), "Pendulum-v1", seed=0, n_policies=3, **hyperparams)
    eval_env = Monitor(gym.make("Pendulum-v1"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=-250, verbose=0)
    callback = EvalCallback(eval_env, callback_on_new_best=stop, n_eval_episodes=10, eval_freq=2_000, verbose=0)
    model.learn(budget, callback=callback)
    assert callback.best_mean_reward >= -250, f"best mean return {callback.best_mean_reward}"


@pytest.mark.slow
@pytest.mark.parametrize("algo, model_class, first_pass", [("dspg", DSPG, "7.5k"), ("sql", SQL, "5k")])
def test_learns_pendulum(algo, model_class, first_pass):
    """From zoo_configs/<algo>.yml: mean return >= -250 over 10 deterministic episodes within 15k steps,
    evaluated every 2.5k steps (seed 0 was at about -75 from ``first_pass`` steps when the test was written)."""
    hyperparams = load_hyperparams(algo, "Pendulum-v1")
    budget = hyperparams.pop("n_timesteps")
    assert budget == 15_000
    model = model_class(hyperparams.pop("policy"), "Pendulum-v1", seed=0, **hyperparams)
    eval_env = Monitor(gym.make("Pendulum-v1"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=-250, verbose=0)
    callback = EvalCallback(eval_env, callback_on_new_best=stop, n_eval_episodes=10, eval_freq=2_500, verbose=0)
    model.learn(budget, callback=callback)
    assert callback.best_mean_reward >= -250, f"best mean return {callback.best_mean_reward} ({first_pass} expected)"


@pytest.mark.slow
@pytest.mark.parametrize(
    "variant",
    [
        dict(replay_buffer_class=EREReplayBuffer, replay_buffer_kwargs=dict(c_min=2500)),
        dict(replay_buffer_class=PrioritizedEREReplayBuffer, replay_buffer_kwargs=dict(c_min=2500)),
        dict(entropy="tsallis", entropic_index=2.0),
        dict(precision="bf16"),
    ],
    ids=["ere", "per_ere", "tsallis_q2", "bf16"],
)
def test_maxent_sac_variant_solves_pendulum(variant):
    """Each continuous variant of the benchmark learns: mean return >= -250 over 10 deterministic episodes within
    15k steps on Pendulum-v1 (the zoo's learning rate 1e-3, nets [64, 64] to keep the check cheap), evaluated
    every 2.5k steps."""
    if variant.get("precision") == "bf16" and not bf16_is_fast(th.device("cpu")):
        # bf16 would train in float32 here (the other checks cover it); forced, emulated bf16 runs 3.5x slower
        pytest.skip("this CPU has neither AMX nor AVX-512 BF16, where precision='bf16' trains in float32")
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", seed=0, learning_rate=1e-3, policy_kwargs=dict(net_arch=[64, 64]),
                      **variant)  # fmt: skip
    eval_env = Monitor(gym.make("Pendulum-v1"))
    stop = StopTrainingOnRewardThreshold(reward_threshold=-250, verbose=0)
    callback = EvalCallback(eval_env, callback_on_new_best=stop, n_eval_episodes=10, eval_freq=2_500, verbose=0)
    model.learn(15_000, callback=callback)
    assert callback.best_mean_reward >= -250, f"best {callback.best_mean_reward} after {model.num_timesteps} steps"
