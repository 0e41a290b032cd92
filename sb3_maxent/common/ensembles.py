"""Ensembles of policies (Chen & Peng 2019, arXiv 1902.05551, after bootstrapped DQN): ``n_policies = K > 1``.

:class:`PolicyEnsembleMixin` gives :class:`~sb3_maxent.common.off_policy.MaxEntOffPolicyAlgorithm` its K actors,
the member that plays each episode, the value-based ``predict`` and the one optimizer step of all members. It
holds no maths of its own: each algorithm's ``_gradient_step`` computes the members' losses.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.type_aliases import MaybeCallback, PyTorchObs

from sb3_maxent.common.optimizers import policy_optimizer_kwargs

#: Rules of ``predict`` for an ensemble outside data collection.
ENSEMBLE_PREDICT_RULES = ("value", "first")


def check_ensemble(n_policies: object, ensemble_predict: object) -> None:
    """Raise a ``ValueError`` for a ``n_policies`` that is not a positive integer or an unknown ``ensemble_predict``."""
    if int(n_policies) != n_policies or n_policies < 1:  # type: ignore[call-overload, operator]
        raise ValueError(f"n_policies must be a positive integer (1: no ensemble), got {n_policies!r}")
    if ensemble_predict not in ENSEMBLE_PREDICT_RULES:
        raise ValueError(f"ensemble_predict={ensemble_predict!r}: use one of {ENSEMBLE_PREDICT_RULES}")


class PolicyEnsembleMixin:
    """The ensemble side of an SB3 off-policy algorithm; put it before ``OffPolicyAlgorithm`` in the bases.

    It owns ``n_policies``, ``ensemble_predict``, the members (``actors``), the member of each env's episode and
    their generator, and what of them is saved (:meth:`_ensemble_save_params`). The algorithm calls
    :meth:`_init_ensemble` in ``__init__`` and :meth:`_setup_ensemble` in ``_setup_model``, and implements
    :meth:`_ensemble_score`.
    """

    n_policies: int
    ensemble_predict: str
    _episode_members: np.ndarray | None
    _collecting: bool
    actors: list[Any]

    def _init_ensemble(self, n_policies: int, ensemble_predict: str) -> None:
        """Check and keep the constructor's ``n_policies`` and ``ensemble_predict``."""
        check_ensemble(n_policies, ensemble_predict)
        self.n_policies, self.ensemble_predict = int(n_policies), ensemble_predict
        self._episode_members = None
        self._collecting = False

    def _setup_ensemble(self, actor: Any) -> None:
        """With ``n_policies = K > 1``: K actors, one replay buffer, shared critics and temperature.

        Member 0 is ``actor``, the policy's (None for a policy without one: SoftDQN's); members 1..K-1 live in
        ``policy.extra_actors`` (so the policy's state dict and ``save`` hold them all), each with its own
        optimizer. Every gradient step updates every member on the same batch against the shared critics, whose
        soft target averages the members' soft values (the uniform mixture of the members, which is what collects
        the data). Each episode of each env is played by one member drawn uniformly with a generator seeded by
        ``seed``.
        """
        self.actors = [] if actor is None else [actor]
        if self.n_policies == 1:
            return
        extra = []
        for _ in range(self.n_policies - 1):
            member = self.policy.make_actor()
            member.optimizer = self.policy.optimizer_class(  # type: ignore[call-arg]
                member.parameters(), lr=self.lr_schedule(1), **policy_optimizer_kwargs(self.policy)
            )
            extra.append(member)
        self.policy.extra_actors = th.nn.ModuleList(extra)
        self.actors = [actor, *extra]
        # load() restores the generator saved with the model before it calls _setup_model
        self._ensemble_rng = self.__dict__.get("_ensemble_rng") or np.random.default_rng(self.seed)

    def _ensemble_save_params(self) -> list[str]:
        """The optimizers of members 1..K-1, saved beside the policy (whose state dict holds their weights)."""
        return [f"policy.extra_actors.{i}.optimizer" for i in range(self.n_policies - 1)]

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "actors"]  # type: ignore[misc]

    def _draw_members(self, env_indices: np.ndarray) -> None:
        """Draw the member that plays the next episode of each env in ``env_indices``."""
        if self._episode_members is None or len(self._episode_members) != self.n_envs:
            self._episode_members = self._ensemble_rng.integers(self.n_policies, size=self.n_envs)
        else:
            self._episode_members[env_indices] = self._ensemble_rng.integers(self.n_policies, size=len(env_indices))

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> Any:
        result = super()._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)
        if self.n_policies > 1 and (reset_num_timesteps or self._episode_members is None):
            self._draw_members(np.arange(self.n_envs))  # the env was reset: new episodes
        return result

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: Any,
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        if self.n_policies > 1 and dones.any():
            self._draw_members(np.flatnonzero(dones))

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        self._collecting = True  # predict() acts with each env's member of the episode
        try:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        finally:
            self._collecting = False

    def _ensemble_score(self, observations: PyTorchObs, actions: th.Tensor) -> th.Tensor:
        """Value of ``actions`` (in the policy's action format) under the critics, shape (B,): min over critics."""
        raise NotImplementedError

    def _best_members(self, observation: Any) -> np.ndarray:
        """Per state, the member whose deterministic action has the highest :meth:`_ensemble_score`."""
        self.policy.set_training_mode(False)
        for actor in self.actors[1:]:  # the policy's set_training_mode reaches member 0 only
            actor.set_training_mode(False)
        obs_tensor, _ = self.policy.obs_to_tensor(observation)
        with th.no_grad():
            scores = th.stack([self._ensemble_score(obs_tensor, actor(obs_tensor, True)) for actor in self.actors])
        return scores.argmax(dim=0).cpu().numpy()

    def _members_predict(self, observation: Any, members: np.ndarray, deterministic: bool, **kwargs: Any) -> Any:
        """SB3's ``predict`` with member ``members[i]`` acting on row i (each distinct member runs once)."""
        per_member = {}
        try:
            for k in np.unique(members):
                self.policy.actor = self.actors[k]
                per_member[k] = super().predict(observation, deterministic=deterministic, **kwargs)
        finally:
            self.policy.actor = self.actors[0]
        first = per_member[members[0]]
        if len(per_member) == 1:
            return first
        actions = np.stack([per_member[k][0][i] for i, k in enumerate(members)])
        return actions, first[1]

    def predict(
        self,
        observation: Any,
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """SB3's ``predict``; with an ensemble, the acting member follows ``ensemble_predict``.

        During data collection each env's member of the episode acts. Otherwise ``"first"`` lets member
        0 act and ``"value"`` the member whose deterministic action the (shared) critics value most at that
        state, which then acts deterministically or samples as asked (EAC's value-based selection).
        """
        kwargs = dict(state=state, episode_start=episode_start)
        if self.n_policies == 1 or (not self._collecting and self.ensemble_predict == "first"):
            return super().predict(observation, deterministic=deterministic, **kwargs)
        if self._collecting:
            if self._episode_members is None:
                self._draw_members(np.arange(self.n_envs))
            members = self._episode_members
        else:
            members = self._best_members(observation)
        return self._members_predict(observation, members, deterministic, **kwargs)

    def _actors_step(self, losses: list[th.Tensor]) -> th.Tensor:
        """One optimizer step of every actor (the ensemble's members, or the one actor) on its own loss: the
        losses are summed for one backward pass, each reaching only its own member's parameters. Returns their
        mean, detached (on the device: :func:`~sb3_maxent.common.off_policy.log_means` reads it).
        """
        for actor in self.actors:
            actor.optimizer.zero_grad()
        total = th.stack(losses)
        total.sum().backward()
        for actor in self.actors:
            actor.optimizer.step()
        return total.detach().mean()
