"""ERE, PER and PER+ERE replay buffers: windows, frequencies, weights, priorities, state."""

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl

from sb3_maxent import SACD, EREReplayBuffer, MaxEntSAC, PrioritizedEREReplayBuffer, PrioritizedReplayBuffer
from sb3_maxent.common.buffers import SumTree, ere_window

OBS = spaces.Box(-np.inf, np.inf, (1,), np.float32)
ACT = spaces.Box(-1, 1, (1,), np.float32)


def fill(buffer, n_rows, start=0, timeout_every=0):
    """Row r, env e holds the transition number (start + r) * n_envs + e as its observation."""
    n_envs = buffer.n_envs
    for row in range(start, start + n_rows):
        ids = row * n_envs + np.arange(n_envs, dtype=np.float32)
        timeout = timeout_every > 0 and row % timeout_every == 0
        infos = [{"TimeLimit.truncated": timeout} for _ in range(n_envs)]
        done = np.full(n_envs, float(timeout))
        buffer.add(ids[:, None], ids[:, None] + 0.5, np.zeros((n_envs, 1)), np.ones(n_envs), done, infos)


def sampled_ids(samples):
    return samples.observations.flatten().numpy().astype(np.int64)


# --- sum tree ----------------------------------------------------------------------------------------------
def test_sum_tree_matches_cumsum():
    rng = np.random.default_rng(0)
    tree = SumTree(37)
    values = rng.uniform(0, 2, size=37)
    tree.set(np.arange(37), values)
    tree.set(np.array([3, 3, 10]), np.array([5.0, 0.25, 0.0]))  # repeated index: the last write wins
    values[3], values[10] = 0.25, 0.0
    assert tree.total == pytest.approx(values.sum())
    cumsum = np.concatenate([[0.0], np.cumsum(values)])
    for leaf in (0, 1, 10, 36):
        assert tree.prefix(leaf) == pytest.approx(cumsum[leaf])
    masses = rng.uniform(0, values.sum(), size=1000)
    expected = np.searchsorted(cumsum, masses, side="right") - 1
    assert np.array_equal(tree.find(masses), expected)
    assert 10 not in tree.find(masses)  # zero-priority leaves are never found


@pytest.mark.parametrize("capacity, batch", [(5000, 256), (5000, 3), (2, 1), (1, 1), (300_000, 256)])
def test_sum_tree_nodes_are_their_childrens_sums_after_batched_sets(capacity, batch):
    """``set`` recomputes the touched parents on deep levels and whole levels near the root; every node must be
    its children's sum, bit for bit a tree rebuilt from the leaves level by level, and ``find`` must agree with a
    scalar descent."""
    rng = np.random.default_rng(1)
    tree = SumTree(capacity)
    for _ in range(30):
        leaves = rng.integers(0, capacity, size=batch)
        tree.set(leaves, rng.uniform(0, 1, size=batch) ** 0.6)
    rebuilt = np.zeros_like(tree.nodes)
    rebuilt[tree.first_leaf :] = tree.nodes[tree.first_leaf :]
    for node in range(tree.first_leaf - 1, 0, -1):
        rebuilt[node] = rebuilt[2 * node] + rebuilt[2 * node + 1]
    assert np.array_equal(tree.nodes, rebuilt)

    def descend(mass: float) -> int:
        node = 1
        while node < tree.first_leaf:
            if mass >= tree.nodes[2 * node]:
                mass, node = mass - tree.nodes[2 * node], 2 * node + 1
            else:
                node = 2 * node
        return node - tree.first_leaf

    masses = rng.uniform(0, tree.total, size=64)
    assert tree.find(masses).tolist() == [descend(m) for m in masses]
    assert tree.find(np.array([])).shape == (0,)


# --- ERE ---------------------------------------------------------------------------------------------------
def test_ere_window_formula_and_sampling():
    buffer = EREReplayBuffer(10_000, OBS, ACT, device="cpu", eta0=0.994, c_min=500, period=1000)
    fill(buffer, 10_000)
    n = 10_000
    # c_k = max(N eta^(k 1000 / K), c_min), K = 1000, N the capacity (here also the number stored)
    assert buffer.window(1, 1000) == int(n * 0.994**1)
    assert buffer.window(100, 1000) == int(n * 0.994**100)
    assert buffer.window(1000, 1000) == 500  # N eta^1000 = 24 < c_min
    assert buffer.window(20, 100) == int(n * 0.994**200)  # a shorter sweep shrinks faster
    np.random.seed(0)
    previous = n + 1
    for k in range(1, 1001):
        window = buffer.window(k, 1000)
        ids = sampled_ids(buffer.sample(64))
        assert buffer.k == k
        assert ids.min() >= n - window, (k, ids.min(), window)  # only the newest c_k transitions
        assert window <= previous
        previous = window
    assert buffer.k == 1000
    buffer.sample(8)
    assert buffer.k == 1  # the period restarts across calls


def test_ere_uses_the_whole_window():
    buffer = EREReplayBuffer(1000, OBS, ACT, device="cpu", c_min=100, period=1000)
    fill(buffer, 1000)
    np.random.seed(1)
    ids = sampled_ids(buffer.sample(1000))  # k = 1: window int(1000 * 0.994) = 994
    assert ids.min() < 100 and ids.max() == 999


def test_ere_window_is_relative_to_capacity():
    """N is the buffer's capacity (the paper and the authors' replay_size), the window clipped to what is stored."""
    # hand-computed: N = 1M, eta = 0.994, K = 1000
    assert ere_window(1_000_000, 100_000, 0.994, 1, 1000, 5000) == 100_000  # 994,000 clipped to the 100k stored
    assert ere_window(1_000_000, 100_000, 0.994, 500, 1000, 5000) == int(1_000_000 * 0.994**500)  # 49,563
    assert ere_window(1_000_000, 100_000, 0.994, 1000, 1000, 5000) == 5000  # 2,430 raised to c_min
    # the mean window over a sweep at step 100k of 1M (eta = 0.994 + 0.006 * 0.1 = 0.9946) with a 1M buffer:
    # the authors' 60.1k transitions; N = stored, the package's old reading, gave 19.7k
    mean = np.mean([ere_window(1_000_000, 100_000, 0.9946, k, 1000, 5000) for k in range(1, 1001)])
    assert mean == pytest.approx(60_100, rel=0.005)
    stored_mean = np.mean([ere_window(100_000, 100_000, 0.9946, k, 1000, 5000) for k in range(1, 1001)])
    assert stored_mean == pytest.approx(19_700, rel=0.01)
    buffer = EREReplayBuffer(10_000, OBS, ACT, device="cpu", c_min=50, period=1000)
    fill(buffer, 2000)
    assert buffer.window(1, 1000) == 2000  # int(10,000 * 0.994) = 9,940, clipped to the 2,000 stored
    assert buffer.window(300, 1000) == int(10_000 * 0.994**300)  # 1,641: relative to the capacity, not to 2,000


def test_ere_wrap_around_and_timeouts():
    buffer = EREReplayBuffer(1000, OBS, ACT, device="cpu", c_min=50, period=1000)
    fill(buffer, 1300, timeout_every=7)  # wrapped: rows hold transitions 300..1299, pos = 300
    assert buffer.full and buffer.pos == 300
    np.random.seed(2)
    buffer.k = 999  # the next sample is k = 1000: the smallest window, the newest c_min = 50 transitions
    samples = buffer.sample(256)
    ids = sampled_ids(samples)
    assert ids.min() >= 1300 - 50 and ids.max() <= 1299
    # the window of the newest 400 transitions crosses the end of the array
    buffer.c_min, buffer.k = 400, 999
    ids = sampled_ids(buffer.sample(2000))
    assert ids.min() >= 900 and {999, 1000}.issubset(set(ids))
    # timeouts are not terminations
    timeout_ids = ids[ids % 7 == 0]
    assert len(timeout_ids) > 0
    samples = buffer.sample(2000)
    ids = sampled_ids(samples)
    assert (samples.dones.flatten()[th.as_tensor(ids % 7 == 0)] == 0).all()


def test_ere_counts_transitions_with_several_envs():
    buffer = EREReplayBuffer(4000, OBS, ACT, device="cpu", n_envs=4, c_min=40, period=1000)
    assert buffer.buffer_size == 1000  # SB3 counts buffer_size in transitions and stores rows of n_envs
    fill(buffer, 500)  # 2000 transitions
    assert buffer.n_transitions() == 2000
    assert buffer.window(1, 1000) == 2000  # int(4000 * 0.994) = 3976 transitions, clipped to the 2000 stored
    assert buffer.window(200, 1000) == int(4000 * 0.994**200)
    buffer.k = 999
    np.random.seed(3)
    ids = sampled_ids(buffer.sample(4000))
    # c_k = 40 transitions = the newest 10 rows of 4 envs
    assert ids.min() >= 2000 - 40 and len(set(ids % 4)) == 4


def test_ere_rollout_period_is_the_papers_schedule():
    buffer = EREReplayBuffer(1000, OBS, ACT, device="cpu", c_min=10, period="rollout")
    fill(buffer, 600)
    buffer.sample(4)  # the updates after the first 600 steps
    assert buffer.sweep_length == 600
    for _ in range(3):  # the end of each "episode" of 100 steps: K = 100 updates, k = 1..100
        fill(buffer, 100, start=buffer.pos)
        ks = []
        for _ in range(100):
            buffer.sample(4)
            ks.append(buffer.k)
        assert ks == list(range(1, 101)) and buffer.sweep_length == 100


def test_ere_eta_annealing():
    buffer = EREReplayBuffer(1000, OBS, ACT, device="cpu", eta0=0.99, c_min=10)
    fill(buffer, 1000)
    assert buffer.eta == pytest.approx(0.99)
    buffer.set_progress(0.5)
    assert buffer.eta == pytest.approx(0.995)
    buffer.set_progress(0.0)
    assert buffer.eta == 1.0 and buffer.window(1000, 1000) == 1000  # uniform replay at the end


# --- PER ---------------------------------------------------------------------------------------------------
def test_per_frequencies_follow_priorities():
    buffer = PrioritizedReplayBuffer(100, OBS, ACT, device="cpu", alpha=0.6)
    fill(buffer, 8)
    td = np.array([0.0, 1.0, 2.0, 4.0, 0.5, 8.0, 0.1, 3.0])
    buffer.update_priorities(np.arange(8), td)
    expected = (td + buffer.eps) ** 0.6
    expected /= expected.sum()
    np.random.seed(4)
    counts = np.zeros(8)
    draws = 200 * 256
    for _ in range(200):
        counts += np.bincount(buffer.sample(256).indices, minlength=8)[:8]
    chi2 = ((counts - draws * expected) ** 2 / (draws * expected)).sum()
    assert chi2 < 24.3  # chi-square, 7 degrees of freedom, p = 0.001
    assert counts[0] < 5  # |delta| = 0: only eps^alpha of mass


def test_per_weights_and_annealed_beta():
    buffer = PrioritizedReplayBuffer(100, OBS, ACT, device="cpu", alpha=1.0, beta0=0.5)
    fill(buffer, 4)
    buffer.update_priorities(np.arange(4), np.array([1.0, 1.0, 2.0, 4.0]) - buffer.eps)
    np.random.seed(5)
    samples = buffer.sample(64)
    probs = np.array([1.0, 1.0, 2.0, 4.0])[samples.indices] / 8.0
    expected = (4 * probs) ** -0.5
    assert np.allclose(samples.weights.flatten().numpy(), expected / expected.max(), rtol=1e-5)
    assert samples.weights.max().item() == pytest.approx(1.0)
    assert samples.weights.shape == (64, 1)
    buffer.set_progress(0.0)
    assert buffer.beta == 1.0


def test_per_new_transitions_get_max_priority():
    buffer = PrioritizedReplayBuffer(10, OBS, ACT, device="cpu", alpha=1.0)
    fill(buffer, 3)
    buffer.update_priorities(np.array([0]), np.array([9.0]))
    fill(buffer, 1, start=3)
    assert buffer.tree.get(np.array([3]))[0] == pytest.approx(9.0 + buffer.eps)
    with pytest.raises(ValueError, match="NaN"):
        buffer.update_priorities(np.array([0]), np.array([np.nan]))


def test_prioritized_ere_stays_in_window_and_follows_priorities():
    buffer = PrioritizedEREReplayBuffer(1000, OBS, ACT, device="cpu", n_envs=2, alpha=1.0, c_min=20, period=1000)
    fill(buffer, 700)  # 500 rows of 2 envs, wrapped: 1000 transitions stored, newest is 1399
    leaves = np.arange(1000)
    buffer.update_priorities(leaves, np.where(leaves % 2 == 0, 3.0, 1.0) - buffer.eps)  # env 0 three times env 1
    buffer.k = 999
    np.random.seed(6)
    samples = buffer.sample(4000)
    ids = sampled_ids(samples)
    assert ids.min() >= 1400 - 20
    share_env0 = np.mean(ids % 2 == 0)
    assert share_env0 == pytest.approx(0.75, abs=0.03)
    assert samples.weights.max().item() == pytest.approx(1.0)
    # a window that crosses the end of the ring buffer
    buffer.c_min, buffer.k = 600, 999
    ids = sampled_ids(buffer.sample(4000))
    assert ids.min() >= 1400 - 600 and {999, 1000}.issubset(set(ids))


# --- common to all three -----------------------------------------------------------------------------------
BUFFERS = [
    (EREReplayBuffer, dict(c_min=10, period=50)),
    (PrioritizedReplayBuffer, dict()),
    (PrioritizedEREReplayBuffer, dict(c_min=10, period=50)),
]


@pytest.mark.parametrize("buffer_class, kwargs", BUFFERS)
def test_save_load_and_same_draws(buffer_class, kwargs, tmp_path):
    buffer = buffer_class(300, OBS, ACT, device="cpu", n_envs=2, **kwargs)
    fill(buffer, 400)
    buffer.set_progress(0.7)
    np.random.seed(7)
    for _ in range(13):
        samples = buffer.sample(16)
        if hasattr(samples, "indices"):
            buffer.update_priorities(samples.indices, np.random.uniform(0, 3, size=16))
    save_to_pkl(tmp_path / "buffer.pkl", buffer)
    loaded = load_from_pkl(tmp_path / "buffer.pkl")
    assert (loaded.pos, loaded.full, loaded.progress_remaining) == (buffer.pos, buffer.full, 0.7)
    if hasattr(buffer, "tree"):
        assert np.array_equal(loaded.tree.nodes, buffer.tree.nodes)
        assert loaded.max_priority == buffer.max_priority
    if hasattr(buffer, "k"):
        assert (loaded.k, loaded.sweep_length) == (buffer.k, buffer.sweep_length)
    np.random.seed(8)
    a = sampled_ids(buffer.sample(32))
    np.random.seed(8)
    b = sampled_ids(loaded.sample(32))
    assert np.array_equal(a, b)


@pytest.mark.parametrize("buffer_class, kwargs", BUFFERS)
def test_refuses_what_cannot_work(buffer_class, kwargs):
    with pytest.raises(ValueError, match="optimize_memory_usage"):
        buffer_class(100, OBS, ACT, device="cpu", optimize_memory_usage=True, **kwargs)
    with pytest.raises(ValueError, match="Dict"):
        buffer_class(100, spaces.Dict({"a": OBS}), ACT, device="cpu", **kwargs)
    with pytest.raises(ValueError, match="n_steps=3 cannot be combined"):
        MaxEntSAC("MlpPolicy", "Pendulum-v1", replay_buffer_class=buffer_class, n_steps=3)


@pytest.mark.parametrize("model_class, env_id", [(SACD, "CartPole-v1"), (MaxEntSAC, "Pendulum-v1")])
@pytest.mark.parametrize("buffer_class", [PrioritizedReplayBuffer, PrioritizedEREReplayBuffer])
def test_algorithms_update_priorities(model_class, env_id, buffer_class):
    buffer_kwargs = {"c_min": 20} if buffer_class is PrioritizedEREReplayBuffer else {}
    model = model_class(
        "MlpPolicy",
        env_id,
        buffer_size=500,
        learning_starts=100,
        batch_size=16,
        policy_kwargs=dict(net_arch=[16]),
        replay_buffer_class=buffer_class,
        replay_buffer_kwargs=buffer_kwargs,
        seed=0,
    )
    model.learn(100)  # collection only: every stored transition has the initial priority 1
    leaves = np.arange(model.replay_buffer.n_transitions())
    assert np.allclose(model.replay_buffer.tree.get(leaves), 1.0)
    model.learn(20, reset_num_timesteps=False)
    priorities = model.replay_buffer.tree.get(leaves)
    assert (priorities != 1.0).sum() > 16  # TD errors replaced the initial priorities of sampled transitions
    assert model.replay_buffer.beta > model.replay_buffer.beta0  # the algorithm passed its progress


def test_ere_with_sb3_sac_and_tqc():
    from sb3_contrib import TQC
    from stable_baselines3 import SAC, TD3

    from sb3_maxent import ReplayProgressCallback

    for algo in (SAC, TD3, TQC):
        model = algo(
            "MlpPolicy",
            "Pendulum-v1",
            buffer_size=500,
            learning_starts=50,
            batch_size=16,
            policy_kwargs=dict(net_arch=[16]),
            replay_buffer_class=EREReplayBuffer,
            replay_buffer_kwargs=dict(c_min=20, period=100),
        )
        model.learn(150, callback=ReplayProgressCallback())
        assert model.replay_buffer.k > 0
        assert model.replay_buffer.progress_remaining < 1.0


def _never_updated_warnings(model) -> list:
    import warnings as _warnings

    with _warnings.catch_warnings(record=True) as caught:
        _warnings.simplefilter("always")
        model.learn(120)
    return [w for w in caught if "never updated" in str(w.message)]


def _per_small() -> dict:
    """Fresh each time: SB3's SAC writes use_sde into the policy_kwargs it is given."""
    return dict(buffer_size=300, learning_starts=50, batch_size=16, policy_kwargs=dict(net_arch=[8]), seed=0)


def test_prioritized_replay_warns_once_when_no_algorithm_updates_its_priorities():
    """SB3's own SAC never calls update_priorities: the buffer says so once; the package's algorithms never warn."""
    from stable_baselines3 import SAC

    from sb3_maxent import SACD, MaxEntSAC, PrioritizedReplayBuffer

    stale = _never_updated_warnings(
        SAC("MlpPolicy", "Pendulum-v1", replay_buffer_class=PrioritizedReplayBuffer, **_per_small())
    )
    assert len(stale) == 1 and "MaxEntSAC" in str(stale[0].message)
    for algo, env_id in ((MaxEntSAC, "Pendulum-v1"), (SACD, "CartPole-v1")):
        model = algo("MlpPolicy", env_id, replay_buffer_class=PrioritizedReplayBuffer, **_per_small())
        assert not _never_updated_warnings(model)
