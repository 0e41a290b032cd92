"""The batched critic, fused optimizers and foreach target updates compute what SB3's plain ones compute
(sb3_maxent.common.critics, .optimizers, .target_updates; docs/guide/performance.md)."""

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import polyak_update

from sb3_maxent import DSPG, SACD, SQL, MaxEntSAC, SoftDQN
from sb3_maxent.common.critics import BatchedContinuousCritic, critic_q_values, frozen_parameters
from sb3_maxent.common.optimizers import fused_optimizer_kwargs
from sb3_maxent.common.precision import float32_matmul_precision
from sb3_maxent.common.target_updates import polyak_update_foreach

OBS_SPACE = spaces.Box(-1.0, 1.0, (5,))
ACTION_SPACE = spaces.Box(-1.0, 1.0, (3,))


def _critics(cls, seed, n_critics, net_arch):
    th.manual_seed(seed)
    return cls(
        OBS_SPACE,
        ACTION_SPACE,
        net_arch=net_arch,
        features_extractor=FlattenExtractor(OBS_SPACE),
        features_dim=5,
        n_critics=n_critics,
        share_features_extractor=False,
    )


def _sb3_layout_grads(batched: BatchedContinuousCritic) -> dict[str, th.Tensor]:
    """The batched critic's gradients under SB3's parameter names (qf<i>.<j>.weight)."""
    grads = {}
    for index, weight, bias in zip(batched._linear_indices, batched.weights, batched.biases, strict=True):
        for critic in range(batched.n_critics):
            grads[f"qf{critic}.{index}.weight"] = weight.grad[critic].t()
            grads[f"qf{critic}.{index}.bias"] = bias.grad[critic, 0]
    return grads


@pytest.mark.parametrize("n_critics, net_arch", [(2, [64, 64]), (1, [16]), (3, [8, 4]), (2, [])])
def test_batched_critic_same_weights_values_and_gradients_as_sb3(n_critics, net_arch):
    """Built from the same seed, the batched critic starts from SB3's weights; on random inputs its Q-values,
    its parameter gradients and the gradient to the actions equal SB3's to float tolerance."""
    plain = _critics(ContinuousCritic, 7, n_critics, net_arch)
    batched = _critics(BatchedContinuousCritic, 7, n_critics, net_arch)
    assert sum(p.numel() for p in plain.parameters()) == sum(p.numel() for p in batched.parameters())
    initial = {key: value.clone() for key, value in batched.state_dict().items()}
    batched.load_state_dict(plain.state_dict())  # SB3's keys load into the stacked layout
    for key, value in initial.items():
        assert th.equal(value, batched.state_dict()[key]), f"{key}: not SB3's initial weights"

    gen = th.Generator().manual_seed(0)
    obs, actions = th.randn(33, 5, generator=gen), th.rand(33, 3, generator=gen) * 2 - 1
    weights = th.randn(33, n_critics, generator=gen)
    q_plain = th.cat(plain(obs, actions), dim=1)
    q_batched = batched.q_values(obs, actions)
    assert q_batched.shape == (33, n_critics)
    assert th.allclose(q_plain, q_batched, atol=1e-5)
    assert all(th.allclose(a, b, atol=1e-5) for a, b in zip(plain(obs, actions), batched(obs, actions), strict=False))
    assert th.allclose(plain.q1_forward(obs, actions), batched.q1_forward(obs, actions), atol=1e-5)

    (q_plain * weights).sum().backward()
    (q_batched * weights).sum().backward()
    grads = _sb3_layout_grads(batched)
    for name, param in plain.named_parameters():
        assert th.allclose(param.grad, grads[name], atol=1e-4, rtol=1e-4), name


def test_frozen_q_values_give_action_gradients_only():
    """The actor loss's path: the gradient reaches the actions as through SB3's critic, no critic parameter."""
    plain = _critics(ContinuousCritic, 3, 2, [32, 32])
    batched = _critics(BatchedContinuousCritic, 3, 2, [32, 32])
    obs = th.randn(17, 5)
    actions_plain = (th.rand(17, 3) * 2 - 1).requires_grad_(True)
    actions_batched = actions_plain.detach().clone().requires_grad_(True)
    with frozen_parameters(plain):
        q_plain = th.cat(plain(obs, actions_plain), dim=1)
    q_batched = batched.q_values(obs, actions_batched, frozen=True)
    q_plain.min(dim=1).values.sum().backward()
    q_batched.min(dim=1).values.sum().backward()
    assert th.allclose(actions_plain.grad, actions_batched.grad, atol=1e-5)
    assert all(param.grad is None for param in [*plain.parameters(), *batched.parameters()])
    assert all(param.requires_grad for param in [*plain.parameters(), *batched.parameters()])


def test_frozen_parameters_restores_requires_grad_after_an_error():
    net = th.nn.Linear(3, 2)
    net.bias.requires_grad_(False)  # left as the user set it
    with pytest.raises(RuntimeError, match="boom"), frozen_parameters(net):
        assert not net.weight.requires_grad
        raise RuntimeError("boom")
    assert net.weight.requires_grad and not net.bias.requires_grad


def test_batched_critic_refuses_an_incomplete_sb3_state_dict():
    plain = _critics(ContinuousCritic, 1, 2, [8])
    batched = _critics(BatchedContinuousCritic, 1, 2, [8])
    state = plain.state_dict()
    del state["qf1.2.weight"]
    with pytest.raises(RuntimeError, match=r"qf1\.2\.weight|weights"):
        batched.load_state_dict(state)


def test_polyak_update_foreach_equals_sb3():
    gen = th.Generator().manual_seed(1)
    params = [th.randn(4, 3, generator=gen), th.randn(7, generator=gen)]
    target_sb3 = [th.randn(4, 3, generator=gen), th.randn(7, generator=gen)]
    target_ours = [tensor.clone() for tensor in target_sb3]
    polyak_update(params, target_sb3, 0.005)
    polyak_update_foreach(params, target_ours, 0.005)
    assert all(
        th.equal(a, b) for a, b in zip(target_sb3, target_ours, strict=False)
    )  # the same operations: bit for bit
    polyak_update_foreach([], [], 0.5)  # nothing to do (no batch norm statistics)
    with pytest.raises(ValueError, match="target parameters"):
        polyak_update_foreach(params, target_ours[:1], 0.5)


def test_fused_optimizer_kwargs():
    assert fused_optimizer_kwargs(th.optim.Adam, {"eps": 1e-5}) == {"eps": 1e-5, "fused": True}
    assert fused_optimizer_kwargs(th.optim.AdamW, {}) == {"fused": True}
    assert fused_optimizer_kwargs(th.optim.Adam, {"foreach": False}) == {"foreach": False}  # the user's choice
    assert fused_optimizer_kwargs(th.optim.SGD, {"momentum": 0.9}) == {"momentum": 0.9}


def test_fused_adam_takes_the_same_steps():
    gen = th.Generator().manual_seed(2)
    start, grads = th.randn(50, generator=gen), [th.randn(50, generator=gen) for _ in range(20)]
    results = []
    for kwargs in ({}, fused_optimizer_kwargs(th.optim.Adam, {})):
        param = th.nn.Parameter(start.clone())
        optimizer = th.optim.Adam([param], lr=1e-2, **kwargs)
        for grad in grads:
            param.grad = grad.clone()
            optimizer.step()
        results.append(param.detach())
    assert th.allclose(results[0], results[1], atol=1e-6)


def test_policies_use_the_fast_paths_and_can_turn_them_off():
    fast = MaxEntSAC("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8]))
    assert isinstance(fast.critic, BatchedContinuousCritic)
    assert isinstance(fast.critic_target, BatchedContinuousCritic)
    optimizers = [fast.actor.optimizer, fast.critic.optimizer, fast.temperature.optimizer]
    assert all(optimizer.defaults["fused"] for optimizer in optimizers)
    assert "fused" not in fast.policy.optimizer_kwargs  # not saved: a file does not ask for it elsewhere
    plain = MaxEntSAC(
        "MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8], batched_critics=False, fused_optimizer=False)
    )
    assert type(plain.critic) is ContinuousCritic
    assert not plain.actor.optimizer.defaults["fused"]
    user = MaxEntSAC("MlpPolicy", "Pendulum-v1", policy_kwargs=dict(net_arch=[8], optimizer_kwargs={"foreach": True}))
    assert user.critic.optimizer.defaults["foreach"] and not user.critic.optimizer.defaults["fused"]
    sacd = SACD("MlpPolicy", "CartPole-v1", n_policies=2, policy_kwargs=dict(net_arch=[8]))
    assert all(actor.optimizer.defaults["fused"] for actor in sacd.actors)
    assert sacd.critic.optimizer.defaults["fused"]


def test_batched_critics_save_load_and_sb3_layout_files(tmp_path):
    """A model with batched critics round-trips; a file saved with SB3's critic layout (the policy class of
    earlier versions) still loads, into SB3's critic."""
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[8]))
    model.learn(80)
    model.save(tmp_path / "batched.zip")
    loaded = MaxEntSAC.load(tmp_path / "batched.zip")
    assert isinstance(loaded.critic, BatchedContinuousCritic)
    obs = np.zeros((1, 3), dtype=np.float32)
    actions = th.zeros(1, 1)
    obs_tensor = th.as_tensor(obs)
    assert th.allclose(model.critic.q_values(obs_tensor, actions), loaded.critic.q_values(obs_tensor, actions))
    assert np.allclose(model.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])

    from stable_baselines3.sac.policies import SACPolicy

    old = MaxEntSAC(SACPolicy, "Pendulum-v1", learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[8]))
    old.learn(80)
    old.save(tmp_path / "sb3_layout.zip")
    loaded_old = MaxEntSAC.load(tmp_path / "sb3_layout.zip", env=gym.make("Pendulum-v1"))
    assert type(loaded_old.critic) is ContinuousCritic
    before = {key: value.clone() for key, value in loaded_old.critic.state_dict().items()}
    loaded_old.learn(20, reset_num_timesteps=False)  # trains with SB3's critic (frozen actor-loss path)
    after = loaded_old.critic.state_dict()
    assert any(not th.equal(before[key], after[key]) for key in before)  # the critic did learn
    assert all(th.isfinite(value).all() for value in after.values())


def test_matmul_precision_applies_during_training_only():
    previous = th.get_float32_matmul_precision()
    seen = []
    model = MaxEntSAC(
        "MlpPolicy",
        "Pendulum-v1",
        learning_starts=20,
        batch_size=8,
        matmul_precision="medium",
        policy_kwargs=dict(net_arch=[8]),
    )
    original = model._gradient_step

    def spy(*args, **kwargs):
        seen.append(th.get_float32_matmul_precision())
        return original(*args, **kwargs)

    model._gradient_step = spy
    model.learn(25)
    assert seen and set(seen) == {"medium"}
    assert th.get_float32_matmul_precision() == previous
    with float32_matmul_precision(None):
        assert th.get_float32_matmul_precision() == previous
    with pytest.raises(ValueError, match="matmul_precision"):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", matmul_precision="bf16")


@pytest.mark.parametrize(
    "model_class, env_id",
    [
        (MaxEntSAC, "Pendulum-v1"),
        (SACD, "CartPole-v1"),
        (SoftDQN, "CartPole-v1"),
        (DSPG, "Pendulum-v1"),
        (SQL, "Pendulum-v1"),
    ],
)
def test_bf16_mixed_precision_trains_and_stays_finite(model_class, env_id, bf16_anywhere):
    """precision="bf16": the gradient steps run under bfloat16 autocast, with float32 weights; training stays
    finite and the weights move. (Where the CPU has no bf16 hardware, autocast is forced: bf16_anywhere.)"""
    model = model_class("MlpPolicy", env_id, precision="bf16", learning_starts=50, batch_size=32, seed=0,
                        buffer_size=500, policy_kwargs=dict(net_arch=[32]))  # fmt: skip
    seen = []
    original = model._gradient_step

    def spy(*args, **kwargs):
        seen.append(th.is_autocast_enabled("cpu") and th.get_autocast_dtype("cpu") == th.bfloat16)
        return original(*args, **kwargs)

    model._gradient_step = spy
    before = {key: value.clone() for key, value in model.policy.state_dict().items()}
    model.learn(150)
    assert seen and all(seen)
    after = model.policy.state_dict()
    assert all(value.dtype != th.bfloat16 for value in after.values())  # float32 master weights
    assert all(th.isfinite(value).all() for value in after.values() if value.is_floating_point())
    assert any(not th.equal(before[key], after[key]) for key in before)
    losses = [value for key, value in model.logger.name_to_value.items() if key.endswith("loss")]
    assert losses and all(np.isfinite(loss) for loss in losses)
    with pytest.raises(ValueError, match="precision"):
        model_class("MlpPolicy", env_id, precision="fp16")


def test_bf16_reads_the_updated_weights_in_every_gradient_step(bf16_anywhere):
    """Four gradient steps in one train() call equal four calls of one step: no forward pass under autocast reads
    a bfloat16 copy of a weight made before an optimizer step changed it (autocast's weight cache)."""
    weights = []
    for calls, steps in ((1, 4), (4, 1)):
        model = MaxEntSAC("MlpPolicy", "Pendulum-v1", seed=0, precision="bf16", learning_starts=100, batch_size=32,
                          buffer_size=1000, policy_kwargs=dict(net_arch=[32]))  # fmt: skip
        model.learn(101)
        th.manual_seed(1)
        for _ in range(calls):
            model.train(gradient_steps=steps, batch_size=32)
        weights.append(th.cat([param.detach().flatten() for param in model.policy.parameters()]))
    assert th.equal(weights[0], weights[1])


ALL_MODELS = [(MaxEntSAC, "Pendulum-v1"), (SACD, "CartPole-v1"), (SoftDQN, "CartPole-v1"), (DSPG, "Pendulum-v1")]
ALL_MODELS.append((SQL, "Pendulum-v1"))


@pytest.mark.parametrize("model_class, env_id", ALL_MODELS)
def test_bf16_weight_cache_changes_no_number(model_class, env_id, monkeypatch, bf16_anywhere):
    """Within a gradient step a network read again after its optimizer step must not get a cached bf16 copy of
    its old weights: the per-step cache gives bitwise the weights that autocast without a cache gives."""
    from sb3_maxent.common import off_policy, precision

    weights = []
    original = precision.mixed_precision
    for cache in (True, False):
        monkeypatch.setattr(off_policy, "mixed_precision", lambda p, d, cache_weights, c=cache: original(p, d, c))
        model = model_class("MlpPolicy", env_id, seed=0, precision="bf16", learning_starts=64, batch_size=16,
                            buffer_size=500, policy_kwargs=dict(net_arch=[16]))  # fmt: skip
        model.learn(64)
        th.manual_seed(1)
        model.train(gradient_steps=3, batch_size=16)
        weights.append(th.cat([param.detach().flatten() for param in model.policy.parameters()]))
    assert th.equal(weights[0], weights[1])


@pytest.mark.parametrize("model_class, env_id", ALL_MODELS)
def test_every_optimizer_step_clears_the_autocast_cache(model_class, env_id):
    """Each optimizer of a model empties autocast's weight cache when it steps, so a forward pass after the step,
    in the same autocast context, reads the new weights and not the bf16 copy of the old ones."""
    model = model_class("MlpPolicy", env_id, seed=0, buffer_size=100, policy_kwargs=dict(net_arch=[8]))
    n_checked = 0
    x = th.ones(3, 8)
    for optimizer in model._optimizers():
        params = [p for group in optimizer.param_groups for p in group["params"]]
        weight = next((p for p in params if p.dim() == 2), None)
        if weight is None:  # the temperature's: log alpha alone, no product reads it
            continue
        n_checked += 1
        with th.autocast("cpu", dtype=th.bfloat16, cache_enabled=True):
            th.nn.functional.linear(x[:, : weight.shape[1]], weight)  # caches weight's bf16 copy
            for param in params:
                param.grad = th.ones_like(param)
            optimizer.step()
            after_step = th.nn.functional.linear(x[:, : weight.shape[1]], weight)
        with th.autocast("cpu", dtype=th.bfloat16, cache_enabled=False):
            expected = th.nn.functional.linear(x[:, : weight.shape[1]], weight)
        assert th.equal(after_step, expected), type(optimizer)
    assert n_checked >= 1  # the actors' and the critics' (SoftDQN: its Q-network's)


def test_bf16_on_a_cpu_without_it_warns_once_and_keeps_float32(monkeypatch):
    from sb3_maxent.common import precision

    monkeypatch.setattr(precision, "bf16_is_fast", lambda device: False)
    monkeypatch.setattr(precision, "_warned_bf16", False)
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", precision="bf16", learning_starts=20, batch_size=8,
                      buffer_size=200, policy_kwargs=dict(net_arch=[8]))  # fmt: skip
    seen = []
    original = model._gradient_step
    model._gradient_step = lambda *a, **k: (seen.append(th.is_autocast_enabled("cpu")), original(*a, **k))[1]
    with pytest.warns(UserWarning, match="neither AMX nor AVX-512 BF16"):
        model.learn(30)
    assert seen and not any(seen)


def test_bf16_policy_densities_are_computed_in_float32():
    """Under bf16 autocast the actors' outputs are bfloat16, and CPU autocast runs tanh, exp, log and log_softmax in
    their input's dtype. The densities that reach the losses are float32: a squashed action near the bound (here
    u = 5, tanh(u) = 0.99991, which bfloat16 rounds to 1) keeps SB3's correction log(1 - a^2 + 1e-6) = -8.6 per
    dimension, where a bfloat16 computation gives log(1e-6) = -13.8."""
    model = MaxEntSAC("MlpPolicy", "Pendulum-v1", precision="bf16", policy_kwargs=dict(net_arch=[8]), seed=0)
    observations = th.zeros(4, 3)
    saturated = (th.full((4, 1), 5.0), th.full((4, 1), -20.0), {})  # mean 5, std e^-20: u = 5 to 1e-8
    model.actor.get_action_dist_params = lambda obs: tuple(
        t.bfloat16() if isinstance(t, th.Tensor) else t for t in saturated
    )
    with th.autocast("cpu", dtype=th.bfloat16):
        actions, log_prob, _ = model._sample_policy(observations, model.actor)
    assert actions.dtype == log_prob.dtype == th.float32
    gaussian = -0.5 * np.log(2 * np.pi) + 20.0  # N(u; 5, e^-20) at u = 5 (to 1e-8)
    correction = np.log(1 - np.tanh(5.0) ** 2 + 1e-6)  # -8.61
    assert log_prob.flatten() == pytest.approx(gaussian - correction, abs=1e-2)

    dspg = DSPG("MlpPolicy", "Pendulum-v1", precision="bf16", policy_kwargs=dict(net_arch=[8]), seed=0)
    sacd = SACD("MlpPolicy", "CartPole-v1", precision="bf16", policy_kwargs=dict(net_arch=[8]), seed=0)
    with th.autocast("cpu", dtype=th.bfloat16):
        dspg_actions, dspg_log_prob = dspg._sampled_log_prob(dspg.actor, observations)
        probs, log_probs = sacd.actor.action_probs(th.zeros(4, 4))
    assert dspg_actions.dtype == dspg_log_prob.dtype == probs.dtype == log_probs.dtype == th.float32


def test_bf16_sql_particles_are_squashed_in_float32():
    """SQL's sampler ends in tanh, and SVGD's barrier log(1 - a^2 + 1e-6) reads its particles. Under bf16 autocast
    the particles are float32: a pre-tanh output of 5 gives a = 0.99991 and a barrier of -8.6, where a bfloat16
    tanh rounds a to 1 and gives log(1e-6) = -13.8."""
    from sb3_maxent.sql.svgd import squashed_log_target

    model = SQL("MlpPolicy", "Pendulum-v1", precision="bf16", policy_kwargs=dict(net_arch=[8]), seed=0)
    last = model.actor.net[-2]
    with th.no_grad():
        last.weight.zero_()
        last.bias.fill_(5.0)
    with th.autocast("cpu", dtype=th.bfloat16):
        particles = model.actor.sample(th.zeros(4, 3), 6)
        barrier = squashed_log_target(th.zeros(24), 1.0, particles.reshape(-1, 1))
    assert particles.dtype == barrier.dtype == th.float32
    assert particles.detach().flatten() == pytest.approx(np.tanh(5.0), abs=1e-6)
    assert barrier.detach() == pytest.approx(np.log(1 - np.tanh(5.0) ** 2 + 1e-6), abs=1e-3)  # -8.61


def _output_layers(model) -> list[tuple[th.Tensor, th.Tensor]]:
    """(weight, bias) of every output layer of the model's critics (SoftDQN: its Q-network)."""
    if isinstance(model, SoftDQN):
        return [(model.q_net.q_net[-1].weight, model.q_net.q_net[-1].bias)]
    if isinstance(model.critic, BatchedContinuousCritic):
        return [(model.critic.weights[-1], model.critic.biases[-1])]
    return [(q_net[-1].weight, q_net[-1].bias) for q_net in model.critic.q_networks]


def _q_values(model, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """The Q-values as each algorithm computes them in its gradient step."""
    if isinstance(model, SoftDQN):
        return model.q_net(observations)  # (B, A)
    if isinstance(model, SACD):
        return model.critic(observations)  # (B, N, A)
    if isinstance(model, SQL):
        return critic_q_values(model.critic, observations, actions)  # (B, N)
    return model._q_values(model.critic, observations, actions)  # MaxEntSAC, DSPG: (B, N)


@pytest.mark.parametrize(
    "model_class, env_id, batched_critics",
    [
        (MaxEntSAC, "Pendulum-v1", True),
        (MaxEntSAC, "Pendulum-v1", False),
        (DSPG, "Pendulum-v1", True),
        (SQL, "Pendulum-v1", True),
        (SQL, "Pendulum-v1", False),
        (SACD, "CartPole-v1", None),
        (SoftDQN, "CartPole-v1", None),
    ],
)
def test_bf16_keeps_small_differences_between_large_q_values(model_class, env_id, batched_critics):
    """Under bf16 autocast (forced on the CPU) the critics' output layers run in float32: 4096 Q-values near 300
    with a spread of 0.087 keep it, each within 1e-2 of its float32 value. (A Q-value made in bfloat16 at 300 is
    a multiple of 2.0: the batch came out as exactly 300, and every TD error below ~1 was lost.)"""
    policy_kwargs = dict(net_arch=[64])
    if batched_critics is not None:
        policy_kwargs["batched_critics"] = batched_critics
    model = model_class("MlpPolicy", env_id, seed=0, buffer_size=100, policy_kwargs=policy_kwargs)
    generator = th.Generator().manual_seed(0)
    observations = th.randn(4096, model.observation_space.shape[0], generator=generator)
    actions = th.rand(4096, 1, generator=generator) * 2 - 1
    with th.no_grad():
        spread = _q_values(model, observations, actions).std()
        for weight, bias in _output_layers(model):
            weight.mul_(0.087 / spread)
            bias.fill_(300.0)
        expected = _q_values(model, observations, actions)
        with th.autocast("cpu", dtype=th.bfloat16):
            q_values = _q_values(model, observations, actions)
    assert expected.std().item() == pytest.approx(0.087, rel=0.2)
    assert expected.mean().item() == pytest.approx(300.0, abs=1.0)
    assert q_values.dtype == th.float32
    assert (q_values - expected).abs().max().item() < 1e-2
    assert q_values.std().item() == pytest.approx(expected.std().item(), abs=1e-2)
