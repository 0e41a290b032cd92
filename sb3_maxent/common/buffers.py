"""Replay buffers: emphasize recent experience (ERE), prioritized replay (PER), and both together.

All three subclass SB3's ``ReplayBuffer`` and work with ``replay_buffer_class=`` of the package's
algorithms; ``EREReplayBuffer`` also with SB3's ``SAC``, ``TD3`` and sb3-contrib's ``TQC`` (which never
read importance weights; add :class:`ReplayProgressCallback` so that its eta is annealed).

Rows and transitions: SB3 stores ``n_envs`` transitions per row (one per env), so a buffer of
``buffer_size`` rows holds ``buffer_size * n_envs`` transitions. Window sizes and priorities here count
transitions.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from sb3_maxent.common.schedules import AnnealedValue


class PrioritizedReplayBufferSamples(NamedTuple):
    """SB3's ``ReplayBufferSamples`` plus importance weights and the sampled transitions' indices."""

    observations: th.Tensor
    actions: th.Tensor
    next_observations: th.Tensor
    dones: th.Tensor
    rewards: th.Tensor
    discounts: th.Tensor | None
    weights: th.Tensor  # (B, 1), max-normalised importance weights
    indices: np.ndarray  # (B,) transition indices (row * n_envs + env), for update_priorities


class ProgressAwareReplayBuffer(ReplayBuffer):
    """Base of the package's buffers: knows the training progress (set by the algorithm, or by
    :class:`ReplayProgressCallback`) and samples given (row, env) pairs."""

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
    ):
        name = type(self).__name__
        if optimize_memory_usage:
            raise ValueError(
                f"{name} does not support optimize_memory_usage=True (its next observation is the row after, "
                "which recency windows and priorities cannot track): pass optimize_memory_usage=False."
            )
        if isinstance(observation_space, spaces.Dict):
            raise ValueError(f"{name} does not support Dict observation spaces; use SB3's DictReplayBuffer.")
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=False,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.progress_remaining = 1.0

    def set_progress(self, progress_remaining: float) -> None:
        """Training progress, 1 at the start and 0 at the end (SB3's ``_current_progress_remaining``)."""
        self.progress_remaining = float(progress_remaining)

    def n_transitions(self) -> int:
        """Transitions stored (rows times envs)."""
        return self.size() * self.n_envs

    def _recent_rows(self, n_rows: int, size: int) -> np.ndarray:
        """``size`` rows drawn uniformly among the ``n_rows`` most recently written (ring buffer aware)."""
        return (self.pos - 1 - np.random.randint(0, n_rows, size=size)) % self.buffer_size

    def _samples_at(self, rows: np.ndarray, envs: np.ndarray, env: VecNormalize | None) -> list[np.ndarray]:
        """Observations, actions, next observations, dones (terminations only) and rewards of the pairs."""
        return [
            self._normalize_obs(self.observations[rows, envs, :], env),
            self.actions[rows, envs, :],
            self._normalize_obs(self.next_observations[rows, envs, :], env),
            (self.dones[rows, envs] * (1 - self.timeouts[rows, envs])).reshape(-1, 1),
            self._normalize_reward(self.rewards[rows, envs].reshape(-1, 1), env),
        ]


def ere_window(capacity: int, stored: int, eta: float, k: int, sweep_length: int, c_min: int) -> int:
    """ERE's window ``c_k = max(N * eta ** (k * 1000 / K), c_min)`` clipped to ``stored`` (Wang & Ross 2019,
    arXiv 1906.04009, section 3), with N the buffer's capacity, as in the paper and the authors' code.

    :param capacity: N, transitions the buffer can hold
    :param stored: transitions stored now
    :param eta: the current eta
    :param k: the update's index in its sweep, 1..K
    :param sweep_length: K
    :param c_min: the smallest window
    :return: the number of most recent transitions to sample from
    """
    c_k = max(int(capacity * eta ** (k * 1000.0 / sweep_length)), c_min)
    return min(c_k, stored)


class EREReplayBuffer(ProgressAwareReplayBuffer):
    """Emphasize recent experience (Wang & Ross 2019, https://arxiv.org/abs/1906.04009).

    The k-th of K updates samples uniformly from the newest

    ``c_k = max(N * eta ** (k * 1000 / K), c_min)``

    transitions, then clipped to what is stored. N is the buffer's capacity in transitions (the paper's "max
    size of the buffer", ``replay_size`` in the authors' code, github.com/watchernyu/spinningup-drl-prototyping),
    and eta is annealed linearly from ``eta0`` to 1 over training. k counts ``sample()`` calls:

    - ``period=1000`` (an int K, the default): k runs 1..K over K consecutive updates *across*
      ``train()`` calls, so SB3's usual ``train_freq=1, gradient_steps=1`` sweeps the window like one
      paper episode of 1000 updates;
    - ``period="rollout"``: the paper's schedule. K is the number of transitions collected since the
      previous update and k restarts at 1 after each rollout; use it with ``train_freq=(1, "episode"),
      gradient_steps=-1`` (K updates at the end of each episode of K steps).

    The window holds whole rows: ``ceil(c_k / n_envs)`` newest rows, from which a row and an env are
    drawn uniformly.

    k counts the updates of a sweep 1..K, as the paper writes it, and this stays so. The authors' code counts
    them 0..K-1 (``get_ck_list_exp`` in ``spinup/algos/sac_pytorch/sac_combined.py`` computes
    ``replay_size * eta ** (k * 1000 / K)`` for ``k in range(K)``), so its j-th update has the window of the
    package's (j-1)-th, one update wider: on a full 1M buffer with eta = 0.994 the first window is 994,000
    transitions here and 1,000,000 (the whole buffer) there.

    :param eta0: initial eta (paper: 0.994; 1.0 gives uniform replay)
    :param c_min: smallest window, in transitions (paper: 5000)
    :param period: K, or ``"rollout"``
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        eta0: float = 0.994,
        c_min: int = 5000,
        period: int | str = 1000,
    ):
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device,
            n_envs,
            optimize_memory_usage,
            handle_timeout_termination,
        )
        if not (0.0 < eta0 <= 1.0):
            raise ValueError(f"eta0 must lie in (0, 1], got {eta0}")
        if c_min < 1:
            raise ValueError(f"c_min must be >= 1, got {c_min}")
        if period != "rollout" and not (isinstance(period, int) and period >= 1):
            raise ValueError(f"period must be a positive int (updates per sweep) or 'rollout', got {period!r}")
        self.eta0, self.c_min, self.period = eta0, c_min, period
        self.k = 0  # updates done in the current sweep
        self.sweep_length = period if isinstance(period, int) else 0
        self._rows_since_sample = 0
        self.last_window = 0  # c_k of the last sample (train/ere_window)

    @property
    def eta(self) -> float:
        """eta now: linear from eta0 to 1 over training."""
        return AnnealedValue(self.eta0, 1.0)(self.progress_remaining)

    def window(self, k: int, sweep_length: int) -> int:
        """``c_k``, in transitions, for the k-th of ``sweep_length`` updates (never more than stored)."""
        return ere_window(self.buffer_size * self.n_envs, self.n_transitions(), self.eta, k, sweep_length, self.c_min)

    def add(self, *args: Any, **kwargs: Any) -> None:
        super().add(*args, **kwargs)
        self._rows_since_sample += 1

    def _next_window_rows(self) -> int:
        """Advance k and return the number of newest rows to sample from."""
        if self.period == "rollout":
            if self._rows_since_sample > 0:  # a new rollout: K = transitions collected since the last update
                self.sweep_length, self.k = self._rows_since_sample * self.n_envs, 0
        elif self.k >= self.sweep_length:
            self.k = 0
        self._rows_since_sample = 0
        self.k += 1
        k = min(self.k, self.sweep_length)  # "rollout": more updates than steps keep the last window
        self.last_window = self.window(k, self.sweep_length)  # c_k, logged as train/ere_window
        return math.ceil(self.last_window / self.n_envs)

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        n_rows = self._next_window_rows()
        rows = self._recent_rows(n_rows, batch_size)
        envs = np.random.randint(0, self.n_envs, size=batch_size)
        return ReplayBufferSamples(*map(self.to_torch, self._samples_at(rows, envs, env)))


def importance_weights(probs: np.ndarray, count: int, beta: float) -> np.ndarray:
    """PER's importance-sampling weights ``w_i = (N P(i))^-beta / max_j w_j`` (Schaul et al. 2016, arXiv
    1511.05952, section 3.4), normalised by the maximum over the *batch* (``j`` over the sampled transitions),
    as most implementations do; the paper's maximum is over the buffer. In the ERE window, N and P are the
    window's.

    :param probs: (B,) sampling probabilities P(i) of the sampled transitions
    :param count: N, the transitions sampled from
    :param beta: the importance-sampling exponent
    :return: (B,) weights in (0, 1]
    """
    weights = (count * np.asarray(probs, dtype=np.float64)) ** (-beta)
    return weights / weights.max()


class SumTree:
    """Binary sum tree over ``capacity`` leaves, vectorised with numpy (no Python loop over a batch).

    Node 1 is the root, node i has children 2i and 2i+1, leaves start at ``self.first_leaf``.
    """

    def __init__(self, capacity: int):
        self.capacity = capacity
        self.first_leaf = 1 << max(1, math.ceil(math.log2(max(capacity, 2))))
        self.nodes = np.zeros(2 * self.first_leaf, dtype=np.float64)

    @property
    def total(self) -> float:
        return float(self.nodes[1])

    @staticmethod
    def consistent(nodes: np.ndarray, capacity: int) -> bool:
        """Whether ``nodes`` is a tree of ``capacity`` leaves that :meth:`set` could leave: finite priorities >= 0,
        each inner node the sum of its two children, no priority past the capacity (a file's tree is checked so)."""
        first = 1 << max(1, math.ceil(math.log2(max(capacity, 2))))
        if not isinstance(nodes, np.ndarray) or nodes.shape != (2 * first,) or nodes.dtype != np.float64:
            return False
        if not np.isfinite(nodes).all() or (nodes < 0).any():
            return False
        return bool(np.array_equal(nodes[1:first], nodes[2::2] + nodes[3::2]) and not nodes[first + capacity :].any())

    def get(self, leaves: np.ndarray) -> np.ndarray:
        return self.nodes[self.first_leaf + leaves]

    def set(self, leaves: np.ndarray, values: np.ndarray) -> None:
        """Set leaf values and recompute their ancestors: each node the sum of its two children, as always.

        Deep levels recompute the touched parents only, one level per numpy call (a parent listed twice is
        recomputed from the same children); the levels near the root, with at most four nodes per leaf set, are
        recomputed whole as contiguous slices, which costs less than gathering there."""
        nodes = self.first_leaf + np.asarray(leaves, dtype=np.int64).reshape(-1)
        self.nodes[nodes] = values
        if not len(nodes):
            return
        level = self.first_leaf  # the first node of the level that ``nodes`` are on
        while level > 4 * len(nodes):
            nodes >>= 1
            left = nodes << 1
            self.nodes[nodes] = self.nodes[left] + self.nodes[left + 1]
            level >>= 1
        while level > 1:
            level >>= 1
            self.nodes[level : 2 * level] = (
                self.nodes[2 * level : 4 * level : 2] + self.nodes[2 * level + 1 : 4 * level : 2]
            )

    def prefix(self, leaf: int) -> float:
        """Sum of the leaves before ``leaf``."""
        node, total = self.first_leaf + leaf, 0.0
        while node > 1:
            if node % 2 == 1:
                total += self.nodes[node - 1]
            node //= 2
        return total

    def find(self, mass: np.ndarray) -> np.ndarray:
        """Leaf indices i with prefix(i) <= mass < prefix(i + 1), for a batch of masses (one level per step)."""
        nodes = np.ones(len(mass), dtype=np.int64)
        mass = np.array(mass, dtype=np.float64)
        for _ in range(self.first_leaf.bit_length() - 1):
            nodes <<= 1  # the left child
            left = self.nodes[nodes]
            go_right = mass >= left
            np.subtract(mass, left, out=mass, where=go_right)
            nodes += go_right
        return nodes - self.first_leaf


class PrioritizedReplayBuffer(ProgressAwareReplayBuffer):
    """Proportional prioritized replay (Schaul et al. 2016, https://arxiv.org/abs/1511.05952).

    Transition i is drawn with probability ``P(i) = p_i^alpha / sum_j p_j^alpha``, ``p_i = |delta_i| + eps``
    (new transitions get the largest priority seen so far), by stratified sampling over a sum tree. Samples
    carry importance weights ``w_i = (N P(i))^-beta / max_batch w`` and their indices; beta is annealed
    linearly from ``beta0`` to 1 over training. The package's algorithms weight their critic loss by ``w``
    and call :meth:`update_priorities` with the critics' TD errors.

    :param alpha: priority exponent (0 = uniform)
    :param beta0: initial importance-sampling exponent
    :param eps: added to ``|delta|`` so that no transition has zero probability
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        alpha: float = 0.6,
        beta0: float = 0.4,
        eps: float = 1e-6,
        **kwargs: Any,
    ):
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device,
            n_envs,
            optimize_memory_usage,
            handle_timeout_termination,
            **kwargs,  # the ERE arguments of PrioritizedEREReplayBuffer
        )
        if alpha < 0 or not (0.0 <= beta0 <= 1.0) or eps <= 0:
            raise ValueError(f"need alpha >= 0, 0 <= beta0 <= 1 and eps > 0; got {alpha}, {beta0}, {eps}")
        self.alpha, self.beta0, self.eps = alpha, beta0, eps
        self.tree = SumTree(self.buffer_size * self.n_envs)  # SB3 divides buffer_size by n_envs
        self.max_priority = 1.0
        self._sampled_since_update = False  # a batch was sampled and its priorities not yet updated
        self._warned_never_updated = False

    @property
    def beta(self) -> float:
        """beta now: linear from beta0 to 1 over training."""
        return AnnealedValue(self.beta0, 1.0)(self.progress_remaining)

    def add(self, *args: Any, **kwargs: Any) -> None:
        row = self.pos
        super().add(*args, **kwargs)
        leaves = row * self.n_envs + np.arange(self.n_envs)
        self.tree.set(leaves, np.full(self.n_envs, self.max_priority**self.alpha))

    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Set ``p_i = |delta_i| + eps`` for the sampled transitions.

        :param indices: ``samples.indices``
        :param td_errors: (B,) TD errors (the algorithms pass the mean of |Q_i - y| over critics)
        """
        priorities = np.abs(np.asarray(td_errors, dtype=np.float64)).reshape(-1) + self.eps
        if not np.all(np.isfinite(priorities)):
            raise ValueError("update_priorities got NaN or inf TD errors; the critics have diverged")
        self.max_priority = max(self.max_priority, float(priorities.max()))
        self.tree.set(np.asarray(indices), priorities**self.alpha)
        self._sampled_since_update = False

    #: the algorithms that call :meth:`update_priorities` after each sample (SB3's own SAC, TD3 and DQN do not)
    UPDATED_BY = ("SACD", "MaxEntSAC", "SoftDQN", "DSPG", "SQL")

    def _warn_if_never_updated(self) -> None:
        """Warn once when a batch is sampled and the previous one's priorities were never updated: an algorithm
        that does not call :meth:`update_priorities` (SB3's ``SAC``) samples by the priority every transition got
        when it was added, which is not prioritized replay."""
        if self._sampled_since_update and not self._warned_never_updated:
            self._warned_never_updated = True
            warnings.warn(
                f"{type(self).__name__}: a batch was sampled, and the priorities of the one before were never "
                "updated, so every transition keeps the priority it was added with. The algorithms that update "
                f"them are sb3_maxent's {', '.join(self.UPDATED_BY)}; another algorithm must call "
                "update_priorities(samples.indices, td_errors) after each sample.",
                UserWarning,
                stacklevel=4,
            )
        self._sampled_since_update = True

    def _sample_prioritized(
        self, batch_size: int, env: VecNormalize | None, first: int, count: int
    ) -> PrioritizedReplayBufferSamples:
        """Sample among the ``count`` transitions from leaf ``first`` on (wrapping around the buffer)."""
        self._warn_if_never_updated()
        capacity = self.buffer_size * self.n_envs
        end = first + count
        ranges = [(first, end)] if end <= capacity else [(first, capacity), (0, end - capacity)]
        starts = np.array([self.tree.prefix(a) for a, _ in ranges])
        masses = np.array([self.tree.prefix(b) if b < capacity else self.tree.total for _, b in ranges]) - starts
        total = float(masses.sum())

        def leaves_at(u: np.ndarray) -> np.ndarray:
            """Leaves at mass u in [0, total) of the window (u past the first range goes to the second)."""
            u = np.minimum(u, np.nextafter(total, 0.0))
            return self.tree.find(np.where(u >= masses[0], u - masses[0] + starts[-1], u + starts[0]))

        # stratified: one uniform draw in each of batch_size equal slices of the window's mass
        leaves = leaves_at((np.arange(batch_size) + np.random.uniform(size=batch_size)) * (total / batch_size))
        for _ in range(8):  # float round-off can land on an empty neighbour: redraw those few
            empty = self.tree.get(leaves) <= 0
            if not empty.any():
                break
            leaves[empty] = leaves_at(np.random.uniform(size=int(empty.sum())) * total)
        probs = self.tree.get(leaves) / total
        weights = importance_weights(probs, count, self.beta).astype(np.float32).reshape(-1, 1)
        rows, envs = np.divmod(leaves, self.n_envs)
        data = [self.to_torch(x) for x in self._samples_at(rows, envs, env)]
        return PrioritizedReplayBufferSamples(*data, None, self.to_torch(weights), leaves)

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> PrioritizedReplayBufferSamples:
        return self._sample_prioritized(batch_size, env, first=0, count=self.n_transitions())


class PrioritizedEREReplayBuffer(PrioritizedReplayBuffer, EREReplayBuffer):
    """Prioritized replay inside the ERE window (the combined variant of Wang & Ross 2019).

    Each update samples by priority among the newest ``c_k`` transitions (see :class:`EREReplayBuffer`);
    importance weights use the window's size and mass. Keyword arguments are those of both parents
    (``alpha``, ``beta0``, ``eps``, ``eta0``, ``c_min``, ``period``): ``PrioritizedReplayBuffer.__init__``
    passes the ERE ones on along the method resolution order.
    """

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> PrioritizedReplayBufferSamples:
        n_rows = self._next_window_rows()
        oldest_row = (self.pos - n_rows) % self.buffer_size
        return self._sample_prioritized(batch_size, env, first=oldest_row * self.n_envs, count=n_rows * self.n_envs)


class ReplayProgressCallback(BaseCallback):
    """Tells a buffer with ``set_progress`` how far training is, for algorithms that do not (SB3's SAC, TD3,
    sb3-contrib's TQC): ``SAC(..., replay_buffer_class=EREReplayBuffer).learn(n, callback=ReplayProgressCallback())``.
    """

    def _on_step(self) -> bool:
        buffer = getattr(self.model, "replay_buffer", None)
        if isinstance(buffer, ProgressAwareReplayBuffer):
            buffer.set_progress(self.model._current_progress_remaining)
        return True
