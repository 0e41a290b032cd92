"""Checkpoints of a benchmark run: a run cut short resumes where it stopped, from a file that is data only."""

import csv
import json
import os

import numpy as np
import pytest
import torch as th
from sb3_contrib import QRDQN
from stable_baselines3 import DQN, SAC
from stable_baselines3.common.callbacks import BaseCallback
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


def _per_ere_run(seed=3):
    model = MaxEntSAC(
        "MlpPolicy",
        "Pendulum-v1",
        replay_buffer_class=PrioritizedEREReplayBuffer,
        buffer_size=300,
        learning_starts=60,
        batch_size=16,
        train_freq=8,
        gradient_steps=8,
        use_sde=True,
        policy_kwargs=dict(net_arch=[8]),
        seed=seed,
    )
    return model, run.LearningCurve(envs.evaluation_env("Pendulum-v1", seed), 100, 1)


def _configuration(model):
    """Every number and flag of the model and its buffer that a checkpoint must not change."""
    names = checkpoint.MODEL_PROGRESS | checkpoint.MODEL_IGNORED
    own = {k: v for k, v in vars(model).items() if checkpoint._is_scalar(v) and k not in names}
    buffer = {k: v for k, v in vars(model.replay_buffer).items() if checkpoint._is_scalar(v)}
    return own, {k: v for k, v in buffer.items() if k not in checkpoint.BUFFER_PROGRESS}, model.policy.optimizer_class


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    """A PER+ERE run with gSDE at the zoo's 8 updates every 8 steps, past a full buffer, and its checkpoint's
    JSON part and arrays."""
    model, curve = _per_ere_run()
    model.learn(400, callback=curve)
    path = tmp_path_factory.mktemp("saved") / "run.ckpt.npz"
    checkpoint.save(path, ("job",), checkpoint.run_state(model, curve))
    with np.load(path) as data:
        meta = json.loads(str(data["meta"]))
        arrays = {name: data[name] for name in data.files if name != "meta"}
    return meta, arrays


def _snapshot(model):
    """What a refused restore must leave as it was: the weights, the optimizers' state, the counters, the buffer."""
    buffer = model.replay_buffer
    return (
        [p.detach().clone() for p in model.policy.parameters()],
        [len(optimizer.state) for optimizer in (model.actor.optimizer, model.critic.optimizer)],
        {k: v for k, v in vars(model).items() if checkpoint._is_scalar(v)},
        {k: v for k, v in vars(buffer).items() if checkpoint._is_scalar(v)},
        buffer.observations.copy(),
        buffer.tree.nodes.copy(),
        model.action_space.np_random.bit_generator.state,
    )


def _unchanged(before, after):
    params, optimizers, counters, buffer, observations, nodes, generator = before
    return (
        all(th.equal(a, b) for a, b in zip(params, after[0], strict=True))
        and (optimizers, counters, buffer, generator) == (after[1], after[2], after[3], after[6])
        and np.array_equal(observations, after[4])
        and np.array_equal(nodes, after[5])
    )


def _restore_file(path):
    """Restore ``path`` into a fresh run; a refusal must leave the run as it was built (then re-raised)."""
    model, curve = _per_ere_run()
    before, configuration = _snapshot(model), _configuration(model)
    try:
        checkpoint.restore_run_state(model, curve, checkpoint.load(path, ("job",), checkpoint.size_bound(model)), 10**4)
    except checkpoint.CheckpointError:
        assert _unchanged(before, _snapshot(model)), "a refused restore changed the run"
        raise
    return model, configuration


def _restore(meta, arrays, tmp_path, name="run"):
    path = tmp_path / f"{name}.ckpt.npz"
    with open(path, "wb") as file:
        np.savez_compressed(file, meta=np.array(json.dumps(meta)), **arrays)
    return _restore_file(path)


def test_a_zoo_setting_run_past_a_full_buffer_comes_back(saved_run, tmp_path):
    model, before = _restore(*saved_run, tmp_path)
    assert model.num_timesteps == 400 and model.replay_buffer.full and model.replay_buffer.pos == 100
    assert _configuration(model) == before
    model.learn(16, reset_num_timesteps=False)


def _entries(value, path=()):
    """Every (path, value) of a decoded-JSON tree, a path being the keys and indices down to it."""
    yield path, value
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _entries(item, (*path, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _entries(item, (*path, index))


NASTY = [
    -1,
    0,
    1,
    2**31,
    2**64,
    10**30,
    0.5,
    -0.0,
    1e300,
    1.5,
    "x",
    "torch.float64",
    None,
    True,
    False,
    [],
    {},
    [1, 2],
    {"array": "a0"},
    {"tensor": "a0", "dtype": "torch.float64"},
    {"tensor": "a1", "dtype": "torch.uint8"},
    {"object": {}},
    {"dict": [["a", 1]]},
    {"dict": [[["k"], 1]]},
    {"list": [{"tensor": "a2", "dtype": "torch.float32"}] * 3},
    {"tuple": ["MT19937", {"array": "a3"}, 700, 0, 0.0]},
    {"generator": {}},
    {"derived": {"rows": 1}},
]


def test_whatever_a_file_holds_the_restore_raises_checkpoint_error_or_leaves_the_configuration_and_trains(
    saved_run, tmp_path
):
    """The property, over 240 seeded mutations of a real checkpoint's JSON part (a value replaced by one of
    NASTY, a key dropped, a key added): ``load`` and ``restore_run_state`` either raise CheckpointError and
    nothing else, or restore a run whose configuration (every number and flag that is not a counter, and the
    optimizer class) is the live one's, which then trains and checkpoints again without an error."""
    meta, arrays = saved_run
    paths = [path for path, _ in _entries(meta["state"])]
    rng = np.random.default_rng(0)
    refused = restored = 0
    for trial in range(240):
        mutated = json.loads(json.dumps(meta))
        path = paths[int(rng.integers(len(paths)))]
        parent = mutated["state"]
        for key in path[:-1]:
            parent = parent[key]
        action = int(rng.integers(3)) if path else 0
        if not path:
            mutated["state"] = NASTY[int(rng.integers(len(NASTY)))]
        elif action == 0:
            parent[path[-1]] = NASTY[int(rng.integers(len(NASTY)))]
        elif action == 1 and isinstance(parent, dict):
            del parent[path[-1]]
        elif isinstance(parent, list):
            parent.append(NASTY[int(rng.integers(len(NASTY)))])
        else:
            parent["extra"] = 1
        try:
            model, before = _restore(mutated, arrays, tmp_path)
        except checkpoint.CheckpointError:
            refused += 1
            continue
        assert _configuration(model) == before, (trial, path)
        model.learn(16, reset_num_timesteps=False)
        checkpoint.run_state(model, run.LearningCurve(envs.evaluation_env("Pendulum-v1", 0), 100, 1))
        restored += 1
    assert refused and restored  # both branches ran: most mutations are refused, a counter within bounds is not


def _leaves(value, path=()):
    """Every (path, value) of a decoded state: through mappings, lists and tuples, down to scalars, tensors, arrays."""
    yield path, value
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _leaves(item, (*path, key))
    elif isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            yield from _leaves(item, (*path, index))


def _replaced(value, path, new):
    """``value`` with the entry at ``path`` replaced by ``new`` (tuples rebuilt)."""
    if not path:
        return new
    head, rest = path[0], path[1:]
    if isinstance(value, dict):
        return {**value, head: _replaced(value[head], rest, new)}
    items = list(value)
    items[head] = _replaced(items[head], rest, new)
    return tuple(items) if isinstance(value, tuple) else items


def _nasty_value(rng, old):
    """A value a crafted file could hold in ``old``'s place: an extreme element in an array or tensor of ``old``'s
    shape, another shape or dtype, a scalar at a bound, a container."""
    choice = int(rng.integers(6))
    if isinstance(old, np.ndarray) and old.size and choice < 3:
        new = old.copy()
        extreme = [np.iinfo(old.dtype).max if old.dtype.kind in "iu" else 1e30, -1, 2][choice]
        new.flat[int(rng.integers(old.size))] = extreme if old.dtype.kind != "b" else not new.flat[0]
        return new
    if isinstance(old, th.Tensor) and old.numel() and choice < 3:
        new = old.clone()
        new.view(-1)[int(rng.integers(old.numel()))] = [1e30, -1.0, 1e4][choice] if old.is_floating_point() else 7
        return new
    pool = [-1, 0, 1, 10**6, 2**62, 1.5, 1e29, True, None, "x", [], {}, (1, 2), np.zeros((2, 3)), th.ones(3)]
    return pool[int(rng.integers(len(pool)))]


def test_whatever_values_a_file_holds_the_restore_refuses_and_changes_nothing_or_keeps_the_configuration(
    saved_run, tmp_path
):
    """The property again, over 160 seeded mutations of a real checkpoint's decoded state, arrays and tensors
    included (an element set to an extreme, a value of another kind, a key dropped), each written by
    ``checkpoint.save``: the restore raises CheckpointError and leaves the fresh run as built (weights, optimizer
    state, counters, buffer, generators), or restores the live configuration and trains on."""
    meta, arrays = saved_run
    source = tmp_path / "source.ckpt.npz"
    with open(source, "wb") as file:
        np.savez_compressed(file, meta=np.array(json.dumps(meta)), **arrays)
    state = checkpoint.load(source, ("job",))
    paths = [path for path, _ in _leaves(state) if path]
    rng = np.random.default_rng(1)
    refused = restored = 0
    for trial in range(160):
        path = paths[int(rng.integers(len(paths)))]
        old = dict(_leaves(state))[path]
        if rng.random() < 0.15 and isinstance(dict(_leaves(state))[path[:-1]], dict):
            parent = dict(_leaves(state))[path[:-1]]
            mutated = _replaced(state, path[:-1], {k: v for k, v in parent.items() if k != path[-1]})
        else:
            mutated = _replaced(state, path, _nasty_value(rng, old))
        target = tmp_path / "mutated.ckpt.npz"
        try:
            checkpoint.save(target, ("job",), {**mutated, "num_timesteps": state["num_timesteps"]})
        except TypeError:  # a value encode itself refuses to write: no file to read
            continue
        try:
            model, configuration = _restore_file(target)
        except checkpoint.CheckpointError:
            refused += 1
            continue
        assert _configuration(model) == configuration, (trial, path)
        model.learn(16, reset_num_timesteps=False)
        restored += 1
    assert refused > 100 and restored  # weights and moments set within bounds are learned values: restored


@pytest.mark.parametrize(
    "where, value, message",
    [
        (("model", "gamma"), 0.5, "configuration"),
        (("model", "policy_aliases"), 1, "has no number or flag"),  # a class attribute: never set from a file
        (("model", "num_timesteps"), 10**4, "count below 10000"),  # at or past the run's end
        (("buffer", "pos"), 7, "not the buffer of a run at step"),
        (("buffer", "max_priority"), 1e31, "number from 0"),
        (("rng", "numpy"), ["MT19937", "a3", 2147483000, 0, 0.0], "position"),  # numpy would read out of bounds
    ],
)
def test_a_restore_refuses_what_the_run_does_not_hold_before_it_changes_anything(
    saved_run, tmp_path, where, value, message
):
    meta, arrays = saved_run
    mutated = json.loads(json.dumps(meta))
    entries = dict(mutated["state"]["dict"])
    section = entries[where[0]]
    if where[0] == "rng":
        pairs = dict(section["dict"])
        key_array = pairs["numpy"]["tuple"][1]
        value = {"tuple": [value[0], key_array, *value[2:]]}
        next(pair for pair in section["dict"] if pair[0] == "numpy")[1] = value
    elif where[0] == "model" and where[1] == "num_timesteps":
        next(pair for pair in section["dict"] if pair[0] == where[1])[1] = value
        next(pair for pair in mutated["state"]["dict"] if pair[0] == "num_timesteps")[1] = value
    else:
        pairs = [pair for pair in section["dict"] if pair[0] == where[1]]
        if pairs:
            pairs[0][1] = value
        else:
            section["dict"].append([where[1], value])
    with pytest.raises(checkpoint.CheckpointError, match=message):
        _restore(mutated, arrays, tmp_path)


def test_an_archive_member_numpy_would_read_under_another_name_is_refused(saved_run, tmp_path):
    """numpy's NpzFile also reads a member ``x`` (no ``.npy``) as ``x``: the checkpoint's members are ``meta.npy``
    and ``a<n>.npy`` only, so no member escapes the size check by its name."""
    import zipfile

    meta, arrays = saved_run
    path = tmp_path / "alias.ckpt.npz"
    with open(path, "wb") as file:
        np.savez(file, meta=np.array(json.dumps(meta)), **arrays)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr("a0", b"\x93NUMPY")
    with pytest.raises(checkpoint.CheckpointError, match="members are not"):
        checkpoint.load(path, ("job",))
    with pytest.raises(checkpoint.CheckpointError, match="members are not"):
        checkpoint.read_meta(path)


def test_an_array_is_decoded_once_and_as_the_dtype_it_was_stored_in():
    arrays = {"a0": np.zeros(4, dtype=np.uint8)}
    with pytest.raises(checkpoint.CheckpointError, match="referenced twice"):
        checkpoint.decode({"list": [{"array": "a0"}, {"array": "a0"}]}, arrays)
    with pytest.raises(checkpoint.CheckpointError, match="stored as uint8"):
        checkpoint.decode({"tensor": "a0", "dtype": "torch.float64"}, arrays)
    with pytest.raises(checkpoint.CheckpointError, match="deeper"):
        checkpoint.decode(json.loads('{"list": [' * 40 + "1" + "]}" * 40), {})
    with pytest.raises(checkpoint.CheckpointError, match="new key"):
        checkpoint.decode({"dict": [["a", 1], ["a", 2]]}, {})


def _entry(node, *keys):
    """The encoded value at ``keys`` in a checkpoint's JSON part (through its ``{"dict": [[key, value], ...]}``)."""
    for key in keys:
        node = next(pair for pair in node["dict"] if pair[0] == key)[1]
    return node


def _put(node, value, *keys):
    parent = _entry(node, *keys[:-1])
    next(pair for pair in parent["dict"] if pair[0] == keys[-1])[1] = value


def _zero_generator(meta):
    for name in ("action_space", "env0.action_space"):  # one generator under two names
        state = _entry(meta["state"], "rng", "generators", name, "state")
        _put(state, 0, "state")
        _put(state, 0, "inc")


@pytest.mark.parametrize(
    "mutate, message",
    [
        (_zero_generator, "increment is even"),  # PCG64 at state 0, increment 0 draws 0 forever
        (lambda meta: _put(meta["state"], 0.0, "buffer", "max_priority"), "below the initial priority"),
        (lambda meta: _put(meta["state"], 10**400, "curve", "cpu"), "not a number within"),
        (lambda meta: _entry(meta["state"], "curve", "rows")["list"][0]["dict"].append(["seed", 4]), "field other"),
    ],
)
def test_a_restore_refuses_states_a_run_never_reaches(saved_run, tmp_path, mutate, message):
    """Counters and states within their types' bounds that no run reaches, and on which training would fail
    or never end (a degenerate generator, a zero largest priority), and curve rows that would rewrite the CSV's
    identity or overflow a float."""
    meta, arrays = saved_run
    mutated = json.loads(json.dumps(meta))
    mutate(mutated)
    with pytest.raises(checkpoint.CheckpointError, match=message):
        _restore(mutated, arrays, tmp_path)


def test_a_degenerate_generator_state_is_refused_by_its_draws():
    generator = np.random.default_rng(0)
    state = np.random.Generator(np.random.MT19937(0)).bit_generator.state
    state["state"]["key"] = np.zeros(624, dtype=np.uint32)  # MT19937's all-zero key draws 0 forever
    mt = np.random.Generator(np.random.MT19937(1))
    with pytest.raises(checkpoint.CheckpointError, match="degenerate"):
        checkpoint._checked_generator_state(mt, state, "g")
    assert checkpoint._checked_generator_state(generator, generator.bit_generator.state, "g")


def test_a_fixed_temperature_and_unnamed_arrays_are_not_taken_from_a_file(tmp_path):
    """SB3's SAC at a fixed ent_coef keeps it as a tensor without gradient: the run's setting, which a file must
    match; and every array in the archive must be one its state names."""
    model = SAC(
        "MlpPolicy", "Pendulum-v1", ent_coef=0.1, buffer_size=200, learning_starts=50, policy_kwargs={"net_arch": [8]}
    )
    curve = run.LearningCurve(envs.evaluation_env("Pendulum-v1", 0), 100, 1)
    model.learn(100, callback=curve)
    state = checkpoint.run_state(model, curve)
    state["variables"]["ent_coef_tensor"] = th.tensor(-50.0)
    path = tmp_path / "fixed.ckpt.npz"
    checkpoint.save(path, ("job",), state)
    fresh = SAC(
        "MlpPolicy", "Pendulum-v1", ent_coef=0.1, buffer_size=200, learning_starts=50, policy_kwargs={"net_arch": [8]}
    )
    fresh_curve = run.LearningCurve(envs.evaluation_env("Pendulum-v1", 0), 100, 1)
    with pytest.raises(checkpoint.CheckpointError, match="fixed value"):
        checkpoint.restore_run_state(fresh, fresh_curve, checkpoint.load(path, ("job",)))
    assert float(fresh.ent_coef_tensor) == pytest.approx(0.1)
    with np.load(path) as data:
        members = {name: data[name] for name in data.files}
    with open(path, "wb") as file:
        np.savez(file, **members, a999=np.zeros(3))
    with pytest.raises(checkpoint.CheckpointError, match="does not name"):
        checkpoint.load(path, ("job",))


def test_a_checkpoint_that_is_not_a_regular_file_is_refused(saved_run, tmp_path):
    """A committed link (to /dev/stdin, say) is never opened: the runner and --list would wait on it."""
    link = tmp_path / "link.ckpt.npz"
    link.symlink_to("/dev/null")
    with pytest.raises(checkpoint.CheckpointError, match="symbolic link"):  # never followed
        checkpoint.read_meta(link)
    fifo = tmp_path / "fifo.ckpt.npz"
    os.mkfifo(fifo)
    with pytest.raises(checkpoint.CheckpointError, match="regular file"):  # opened without waiting for a writer
        checkpoint.load(fifo, ("job",))


def test_touching_save_now_makes_a_run_write_its_checkpoint_at_its_next_rollout(tmp_path, monkeypatch):
    """A request older than the run is not for it; one made while it runs is answered at the next rollout start,
    once, and the run goes on."""
    request = tmp_path / checkpoint.SAVE_NOW
    request.touch()
    os.utime(request, (1, 1))
    model, curve = _per_ere_run()
    saved = tmp_path / "run.ckpt.npz"
    callback = checkpoint.Checkpoints(saved, ("job",), curve, request)

    class Touch(BaseCallback):
        def _on_step(self):
            if self.num_timesteps == 40:
                os.utime(request, (1e9, 1e9))
            return True

    writes = []
    save = checkpoint.save

    def counting(path, job, state):
        writes.append(state["num_timesteps"])
        save(path, job, state)

    monkeypatch.setattr(checkpoint, "save", counting)
    model.learn(120, callback=[curve, Touch(), callback])
    assert writes == [40] and checkpoint.read_meta(saved)["step"] == 40 and model.num_timesteps == 120


@pytest.mark.parametrize(
    "name, value, message", [("actions", 2.0, "outside the action space"), ("dones", 5.0, "0 and 1")]
)
def test_stored_rows_a_run_never_stores_are_refused(saved_run, tmp_path, name, value, message):
    """SB3 stores a Box action scaled to [-1, 1] and episode ends as 0 or 1: a row past them would index out of
    range or weigh a target wrongly at the first update."""
    meta, arrays = saved_run
    source = tmp_path / "source.ckpt.npz"
    with open(source, "wb") as file:
        np.savez_compressed(file, meta=np.array(json.dumps(meta)), **arrays)
    state = checkpoint.load(source, ("job",))
    rows = state["buffer"][name].copy()
    rows[7] = value
    target = tmp_path / "rows.ckpt.npz"
    checkpoint.save(target, ("job",), {**state, "buffer": {**state["buffer"], name: rows}})
    with pytest.raises(checkpoint.CheckpointError, match=message):
        _restore_file(target)


def test_a_format_1_checkpoint_every_next_observation_uncompressed_still_restores(tmp_path):
    model, curve = _per_ere_run()
    model.learn(200, callback=curve)
    state = checkpoint.run_state(model, curve)
    rows = model.replay_buffer.pos
    state["buffer"]["next_observations"] = model.replay_buffer.next_observations[:rows].copy()
    arrays = {}
    meta = {"format": 1, "job": ["job"], "step": state["num_timesteps"], "state": checkpoint.encode(state, arrays)}
    path = tmp_path / "old.ckpt.npz"
    with open(path, "wb") as file:
        np.savez(file, meta=np.array(json.dumps(meta)), **arrays)
    fresh, _ = _restore_file(path)
    assert np.array_equal(fresh.replay_buffer.next_observations[:rows], model.replay_buffer.next_observations[:rows])
    assert fresh.num_timesteps == 200


def test_a_json_part_that_is_not_text_or_not_a_checkpoints_is_refused(tmp_path):
    """A text member holding a code point past U+10FFFF (str() raises SystemError there), and a step past any
    count, are refused as unreadable, in read_meta too (``--list`` and the zoo table read it)."""
    path = tmp_path / "text.ckpt.npz"
    with open(path, "wb") as file:
        np.savez(file, meta=np.frombuffer(b"\xff\xff\xff\x7f", dtype="<U1"))
    with pytest.raises(checkpoint.CheckpointError, match="cannot be read"):
        checkpoint.read_meta(path)
    with open(path, "wb") as file:
        np.savez(file, meta=np.array(json.dumps({"format": 2, "job": [], "step": 10**400, "state": {}})))
    with pytest.raises(checkpoint.CheckpointError, match="not a count"):
        checkpoint.read_meta(path)
