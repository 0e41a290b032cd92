"""Checkpoints of a benchmark run: a run cut short resumes where it stopped, from a file that is data only."""

import csv
import json

import numpy as np
import pytest
import torch as th
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.logger import configure

from benchmarks import checkpoint, envs, run
from sb3_maxent import DSPG, SACD, SQL, MaxEntSAC, PrioritizedEREReplayBuffer, SoftDQN

th.set_num_threads(1)


class _Killed(Exception):
    pass


def _rows(path):
    with open(path, newline="") as file:
        return list(csv.DictReader(file))


def _cut_short(monkeypatch, checkpoint_when, dies_at):
    """A run that checkpoints at each rollout start whose step ``checkpoint_when`` accepts (as if CHECKPOINT_S had
    passed) and is killed when it reaches step ``dies_at``; returns the real ``LearningCurve._on_step``, to resume."""
    take = checkpoint.Checkpoints._on_rollout_start
    on_step = run.LearningCurve._on_step

    def checkpoints_when(callback):
        if checkpoint_when(callback.model.num_timesteps):
            callback.last = -float("inf")
        take(callback)

    def dies(curve):
        if curve.num_timesteps == dies_at:
            raise _Killed
        return on_step(curve)

    monkeypatch.setattr(checkpoint.Checkpoints, "_on_rollout_start", checkpoints_when)
    monkeypatch.setattr(run.LearningCurve, "_on_step", dies)
    return on_step


def test_a_run_cut_short_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    """The run dies at step 1350; the next start resumes from the checkpoint it took at step 1349, keeps the curve
    it had, and finishes; the CSV counts the resume and the checkpoint is gone."""
    on_step = _cut_short(monkeypatch, checkpoint_when=lambda step: step % 100 == 49, dies_at=1350)
    job = run.Job("discrete", "SACD", "CartPole-v1", 0, 2000)
    with pytest.raises(_Killed):
        run.run_job(job, tmp_path, 500, 1)
    saved = checkpoint.checkpoint_path(job.path(tmp_path))
    assert not job.path(tmp_path).exists() and saved.exists()
    assert checkpoint.read_meta(saved)["step"] == 1349  # train_freq 1: a rollout starts at every step
    assert run.claim_status(job, tmp_path).endswith("(its checkpoint is at step 1349)")
    state = checkpoint.load(saved, (job.suite, job.variant, job.env_id, job.seed, job.steps, 500, 1))
    before = [row["return_mean"] for row in state["curve"]["rows"]]
    assert [row["step"] for row in state["curve"]["rows"]] == [500, 1000]

    monkeypatch.setattr(run.LearningCurve, "_on_step", on_step)
    assert run.run_job(job, tmp_path, 500, 1) == job.path(tmp_path)
    rows = _rows(job.path(tmp_path))
    assert [int(r["step"]) for r in rows] == [500, 1000, 1500, 2000]
    assert [float(r["return_mean"]) for r in rows[:2]] == before
    assert [r["resumed"] for r in rows] == ["0", "0", "1", "1"]
    cpu = [float(r["cpu_seconds"]) for r in rows]
    assert cpu == sorted(cpu) and cpu[0] > 0  # the time before the resume is counted
    assert float(rows[-1]["env_steps_per_cpu_second"]) == pytest.approx(2000 / cpu[-1])
    assert not saved.exists() and not list(tmp_path.rglob("*.tmp"))


def test_a_restored_run_trains_exactly_as_the_saved_one_would_have(tmp_path):
    """Weights, optimizers, the PER+ERE buffer (arrays, sum tree, sweep counters), counters and every RNG come
    back: two more gradient steps give the same weights bit for bit, and the cut episode is marked truncated."""

    def make():
        model = MaxEntSAC(
            "MlpPolicy",
            "Pendulum-v1",
            replay_buffer_class=PrioritizedEREReplayBuffer,
            learning_starts=100,
            batch_size=32,
            policy_kwargs=dict(net_arch=[16, 16]),
            seed=3,
        )
        return model, run.LearningCurve(envs.evaluation_env("Pendulum-v1", 3), 10_000, 1)

    model, curve = make()
    model.learn(250, callback=curve)
    state = checkpoint.run_state(model, curve)
    path = tmp_path / "run.ckpt.npz"
    checkpoint.save(path, ("job",), state)
    model.train(gradient_steps=2, batch_size=32)
    expected = [p.detach().clone() for p in model.policy.parameters()]

    fresh, fresh_curve = make()
    checkpoint.restore_run_state(fresh, fresh_curve, checkpoint.load(path, ("job",)))
    buffer, old = fresh.replay_buffer, model.replay_buffer
    assert fresh.num_timesteps == 250 and fresh._n_updates == model._n_updates - 2
    assert buffer.pos == old.pos == 250 and buffer.k == old.k - 2 and buffer.sweep_length == old.sweep_length
    assert np.array_equal(buffer.observations, old.observations) and np.array_equal(buffer.rewards, old.rewards)
    saved_tree = checkpoint.load(path, ("job",))["buffer"]["tree"]["object"]["nodes"]  # the original's moved on
    assert buffer.tree.total > 0 and np.array_equal(buffer.tree.nodes, saved_tree)
    assert bool(buffer.timeouts[249, 0]) and not bool(old.timeouts[249, 0])  # the cut: a truncation
    fresh.set_logger(configure(None, []))
    fresh.train(gradient_steps=2, batch_size=32)
    for got, want in zip(fresh.policy.parameters(), expected, strict=True):
        assert th.equal(got, want)
    with pytest.raises(checkpoint.CheckpointError, match="is of run"):
        checkpoint.load(path, ("another job",))


@pytest.mark.parametrize(
    "algo, env_id, kwargs",
    [
        (DQN, "CartPole-v1", {}),
        (QRDQN, "CartPole-v1", {}),
        (SACD, "CartPole-v1", {"n_steps": 3}),
        (SoftDQN, "CartPole-v1", {}),
        (SAC, "Pendulum-v1", {}),
        (SQL, "Pendulum-v1", {}),
        (DSPG, "Pendulum-v1", {"baseline": True}),
    ],
)
def test_every_algorithm_the_suites_run_comes_back_exactly(tmp_path, algo, env_id, kwargs):
    def make():
        model = algo(
            "MlpPolicy", env_id, learning_starts=100, batch_size=32, policy_kwargs=dict(net_arch=[16]), seed=1, **kwargs
        )
        return model, run.LearningCurve(envs.evaluation_env(env_id, 1), 10_000, 1)

    model, curve = make()
    model.learn(200, callback=curve)
    assert checkpoint.unsupported(model) is None
    path = tmp_path / "run.ckpt.npz"
    checkpoint.save(path, ("job",), checkpoint.run_state(model, curve))
    model.train(gradient_steps=2, batch_size=32)
    fresh, fresh_curve = make()
    checkpoint.restore_run_state(fresh, fresh_curve, checkpoint.load(path, ("job",)))
    fresh.set_logger(configure(None, []))
    fresh.train(gradient_steps=2, batch_size=32)
    for got, want in zip(fresh.policy.parameters(), model.policy.parameters(), strict=True):
        assert th.equal(got, want)


def test_a_checkpoint_is_read_as_data_only(tmp_path):
    """An object array (a pickle) in the archive is refused, not unpickled; so is a file of the wrong kind."""
    path = tmp_path / "evil.ckpt.npz"
    with open(path, "wb") as file:
        np.savez(
            file,
            meta=np.array(json.dumps({"format": 1, "job": [], "state": {"array": "a0"}})),
            a0=np.array([print], dtype=object),
        )
    with pytest.raises(checkpoint.CheckpointError, match="cannot be read"):
        checkpoint.load(path, ())
    path.write_text("not an archive")
    with pytest.raises(checkpoint.CheckpointError, match="cannot be read"):
        checkpoint.read_meta(path)
    with pytest.raises(checkpoint.CheckpointError, match="unknown tensor dtype"):
        checkpoint.decode({"tensor": "a0", "dtype": "os.system"}, {"a0": np.zeros(1)})


def test_a_checkpoint_of_another_run_stops_the_run_and_is_kept(tmp_path, monkeypatch):
    job = run.Job("discrete", "SACD", "CartPole-v1", 0, 100)
    saved = checkpoint.checkpoint_path(job.path(tmp_path))
    checkpoint.save(saved, ("discrete", "SACD", "CartPole-v1", 1, 100, 50, 1), {"num_timesteps": 7})
    outcome = run._run_job_in_worker((job, tmp_path, 50, 1))[1]
    assert outcome.startswith("FAILED: RuntimeError: cannot resume from ") and "delete it" in outcome
    assert saved.exists() and not job.path(tmp_path).exists()


def test_an_atari_run_cut_short_resumes_on_stacked_frames(tmp_path, monkeypatch):
    """The Atari suite's envs are VecEnvs (frame stacking), its evaluation env too: a run cut short resumes with
    their generators, and its CSV has the curve of a whole run (a small buffer and warm-up, 400 steps)."""
    from dataclasses import replace

    from benchmarks.suites import SUITES, Variant

    small = Variant(SACD, {"buffer_size": 500, "learning_starts": 100, "target_update_interval": 10}, ("sacd", None))
    monkeypatch.setitem(SUITES, "atari", replace(SUITES["atari"], variants={"SACD": small}, parts=[["SACD"]]))
    on_step = _cut_short(monkeypatch, checkpoint_when=lambda step: step == 248, dies_at=300)  # a rollout every 4 steps
    job = run.Job("atari", "SACD", "BreakoutNoFrameskip-v4", 0, 400)
    with pytest.raises(_Killed):
        run.run_job(job, tmp_path, 200, 1)
    saved = checkpoint.checkpoint_path(job.path(tmp_path))
    assert checkpoint.read_meta(saved)["step"] == 248
    monkeypatch.setattr(run.LearningCurve, "_on_step", on_step)
    run.run_job(job, tmp_path, 200, 1)
    rows = _rows(job.path(tmp_path))
    assert [int(r["step"]) for r in rows] == [200, 400] and [r["resumed"] for r in rows] == ["0", "1"]
    assert all(float(r["return_mean"]).is_integer() for r in rows) and rows[-1]["entropy"] != ""
    assert not saved.exists()


@pytest.mark.parametrize("full", [False, True])
def test_next_observations_are_kept_only_where_they_are_not_the_next_row(full):
    """Format 2 keeps a row's next observation only where it differs from the following row's observation (an
    episode's end, the newest row, a full buffer's wrap); putting the rows back gives the array bit for bit."""
    rng = np.random.default_rng(0)
    size = 12
    observations = rng.normal(size=(size, 1, 3)).astype(np.float32)
    observations[8, 0, 1] = 0.0
    next_observations = np.roll(observations, -1, axis=0).copy()
    next_observations[2] = rng.normal(size=(1, 3))  # the newest row of a full buffer at pos 3
    next_observations[4] = rng.normal(size=(1, 3))  # an episode ends at row 4
    next_observations[7, 0, 1] = -0.0  # equal to the next row's 0.0, but not in its bits
    rows = size if full else 9
    state = {"observations": observations[:rows], "next_observations": next_observations[:rows], "pos": 3}
    shared = checkpoint._shared_next_observations(state, full)
    kept = shared["next_observations"]["derived"]["rows"]
    assert kept.tolist() == ([2, 4, 7] if full else [2, 4, 7, 8])
    restored = checkpoint._full_next_observations(shared)["next_observations"]
    assert restored.tobytes() == next_observations[:rows].tobytes()
    assert shared["pos"] == 3 and shared["observations"] is state["observations"]


def test_saved_next_observation_rows_are_checked_before_use():
    observations = np.zeros((5, 1, 2), dtype=np.float32)

    def restore(rows, values):
        derived = {"derived": {"rows": rows, "values": values}}
        checkpoint._full_next_observations({"observations": observations, "next_observations": derived})

    for rows in (np.array([5]), np.array([-1]), np.array([2, 2])):
        with pytest.raises(checkpoint.CheckpointError, match="out of range or repeated"):
            restore(rows.astype(np.int64), np.zeros((len(rows), 1, 2), dtype=np.float32))
    with pytest.raises(checkpoint.CheckpointError, match="do not fit"):
        restore(np.array([1], dtype=np.int64), np.zeros((1, 1, 3), dtype=np.float32))
    with pytest.raises(checkpoint.CheckpointError, match="do not fit"):
        restore(np.array([1], dtype=np.int64), np.zeros((1, 1, 2), dtype=np.float64))
    with pytest.raises(checkpoint.CheckpointError, match="malformed"):
        restore(np.array([1.0]), np.zeros((1, 1, 2), dtype=np.float32))


def test_a_checkpoint_declaring_more_than_the_run_holds_is_refused_before_it_is_unpacked(tmp_path):
    """A compressed member can unpack to far more than its file's size: each member's header is read first and
    the total held to the run's own size (``size_bound``), so no such array is ever allocated."""
    import zipfile

    path = tmp_path / "bomb.ckpt.npz"
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        with archive.open("meta.npy", "w") as member:
            np.lib.format.write_array(member, np.array(json.dumps({"format": 2, "job": [], "state": {}})))
        with archive.open("a0.npy", "w") as member:
            header = {"descr": "<f4", "fortran_order": False, "shape": (10**12,)}
            np.lib.format.write_array_header_1_0(member, header)
            member.write(b"\0" * 64)
    with pytest.raises(checkpoint.CheckpointError, match="declares 4000000000"):
        checkpoint.load(path, (), max_bytes=10**6)
    model = SAC("MlpPolicy", "Pendulum-v1", buffer_size=1000, policy_kwargs={"net_arch": [8]}, device="cpu")
    assert checkpoint.SLACK_BYTES < checkpoint.size_bound(model) < checkpoint.SLACK_BYTES + 10**6


def test_a_checkpoint_sets_only_an_instances_own_numbers_and_flags():
    """A file cannot set a class constant (an instance attribute shadowing it), nor put a string, a list or a
    mapping where the run holds a number, a flag or None."""

    class Holder:
        CONSTANT = 1

        def __init__(self):
            self.count, self.rate, self.flag, self.unset = 0, 0.5, True, None

    holder = Holder()
    checkpoint._set_object_state(holder, {"count": 7, "rate": 1, "flag": False, "unset": 3}, "holder")
    assert (holder.count, holder.rate, holder.flag, holder.unset) == (7, 1, False, 3)
    for state in ({"CONSTANT": 2}, {"count": "7"}, {"flag": 1}, {"count": True}, {"unset": [1]}, {"rate": {}}):
        with pytest.raises(checkpoint.CheckpointError):
            checkpoint._set_object_state(holder, state, "holder")
    assert "CONSTANT" not in vars(holder) and holder.count == 7
