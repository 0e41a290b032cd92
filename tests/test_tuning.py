"""Tuning: 2-trial studies per algorithm on SQLite, export and retrain, failures, and many workers.

The multi-worker tests run on SQLite and, when ``SB3_MAXENT_TEST_POSTGRES_URL`` is set (``.ci/run``
starts a server and sets it), on PostgreSQL; ``SB3_MAXENT_REQUIRE_POSTGRES=1`` turns the missing URL
into a failure instead of a skip.
"""

import math
import signal
import subprocess
import sys
import time
import uuid

import optuna
import pytest
from optuna.trial import TrialState
from rl_zoo3.exp_manager import ExperimentManager

from sb3_maxent.cli import main
from sb3_maxent.zoo import tuning
from sb3_maxent.zoo.exp_manager import MaxEntExperimentManager
from sb3_maxent.zoo.hyperparams import load_hyperparams

TINY = ["--n-evaluations", "1", "--eval-episodes", "1", "--n-startup-trials", "2"]
CASES = [
    ("sacd", "CartPole-v1", ["learning_starts:50"]),
    ("maxent_sac", "Pendulum-v1", ["learning_starts:50"]),
    ("sac_ere", "Pendulum-v1", ["learning_starts:50"]),
    ("soft_dqn", "CartPole-v1", ["learning_starts:50"]),
    ("dspg", "Pendulum-v1", ["learning_starts:50"]),
    ("sql", "Pendulum-v1", ["learning_starts:50"]),
]


@pytest.mark.parametrize("algo, env_id, overrides", CASES)
def test_tune_export_and_train_from_the_export(algo, env_id, overrides, tmp_path, capsys):
    logs = str(tmp_path / "logs")
    # [64, 64] nets and a gradient step every 8 env steps: the round trip is under test here, not the budget
    cheap = ["--fix-params", "net_arch:small", "train_freq:8"]
    assert main(["tune", "--algo", algo, "--env", env_id, "-n", "300", "--n-trials", "2", "-f", logs, *TINY, *cheap,
                 "--hyperparams", *overrides]) == 0  # fmt: skip
    study = optuna.load_study(
        study_name=f"{algo}-{env_id}", storage=f"sqlite:///{tmp_path / 'logs' / algo / 'optuna.db'}"
    )
    assert len(study.trials) == 2
    assert all(t.state in (TrialState.COMPLETE, TrialState.PRUNED) for t in study.trials)
    out = tmp_path / "tuned.yml"
    assert main(["export", "--algo", algo, "--env", env_id, "-f", logs, "-o", str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# tuned: optuna study") and f"trial #{study.best_trial.number}" in text
    entry = load_hyperparams(algo, env_id, conf_file=out)
    assert entry["n_timesteps"] == 300 and entry["learning_starts"] == 50
    assert entry["learning_rate"] == pytest.approx(study.best_trial.params["learning_rate"])
    # the exported file trains, with the zoo command
    assert main(["train", "--algo", algo, "--env", env_id, "--conf-file", str(out), "-f", logs,
                 "--eval-episodes", "1"]) == 0  # fmt: skip
    assert list((tmp_path / "logs" / algo).glob(f"{env_id}_*/{env_id}.zip"))


def _manager(tmp_path, url, algo="sacd", env_id="CartPole-v1"):
    manager = MaxEntExperimentManager(
        None, algo, env_id, str(tmp_path), n_timesteps=200, optimize_hyperparameters=True, storage=url,
        study_name="s", n_evaluations=1, n_eval_episodes=1, hyperparams={"learning_starts": 50},
    )  # fmt: skip
    manager.setup_experiment()
    return manager


def test_nan_and_crashed_trials_fail_with_their_reason(tmp_path, monkeypatch):
    outcomes = iter([float("nan"), RuntimeError("simulated crash"), float("inf"), 7.0])

    def fake_objective(self, trial):
        outcome = next(outcomes)
        if isinstance(outcome, Exception):
            raise outcome
        return outcome

    monkeypatch.setattr(ExperimentManager, "objective", fake_objective)
    manager = _manager(tmp_path, None)
    study = optuna.create_study(direction="maximize")
    study.optimize(manager.objective, n_trials=4, catch=(Exception,))
    states = [t.state for t in study.trials]
    assert states == [TrialState.FAIL, TrialState.FAIL, TrialState.FAIL, TrialState.COMPLETE]
    reasons = [t.user_attrs.get("fail_reason", "") for t in study.trials]
    assert "nan" in reasons[0] and "simulated crash" in reasons[1] and "inf" in reasons[2]
    assert study.best_trial.number == 3 and math.isfinite(study.best_value)


def test_password_is_redacted_and_read_from_the_environment(monkeypatch):
    url = "postgresql+psycopg2://user:s3cret@db.example:5432/optuna"
    assert "s3cret" not in tuning.redact(url) and "db.example" in tuning.redact(url)
    monkeypatch.setenv(tuning.PASSWORD_ENV, "fromenv")
    assert ":fromenv@" in tuning.storage_url("postgresql+psycopg2://user@db.example/optuna", "logs", "sacd")
    assert ":s3cret@" in tuning.storage_url(url, "logs", "sacd")  # a password in the URL wins


@pytest.fixture(params=["sqlite", "postgresql"])
def storage(request, tmp_path):
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'study.db'}"
    return request.getfixturevalue("postgres_url")


def _worker(storage, study_name, log_folder, n_timesteps, *extra):
    command = [
        sys.executable, "-m", "sb3_maxent.cli", "tune", "--algo", "sacd", "--env", "CartPole-v1",
        "-n", str(n_timesteps), "-f", str(log_folder), "--storage", storage, "--study-name", study_name,
        "--heartbeat-interval", "1", "--grace-period", "3", *TINY, "--hyperparams", "learning_starts:50", *extra,
    ]  # fmt: skip
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_three_workers_share_one_study(storage, tmp_path):
    name = f"three-{uuid.uuid4().hex[:8]}"
    workers = [_worker(storage, name, tmp_path, 200, "--n-trials", "4", "--max-total-trials", "6") for _ in range(3)]
    outputs = [w.communicate(timeout=600)[0] for w in workers]
    assert all(w.returncode == 0 for w in workers), outputs
    study = optuna.load_study(study_name=name, storage=storage)
    live = [t for t in study.trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    assert len(live) == 6, [(t.number, t.state, t.user_attrs) for t in study.trials]
    assert not [t for t in study.trials if t.state == TrialState.RUNNING]
    # every trial ran exactly once: distinct parameters (seeds differ per worker), none run twice
    assert len({tuple(sorted(t.params.items())) for t in live}) == 6
    extra = [t for t in study.trials if t.state == TrialState.FAIL]
    assert all("budget reached" in t.user_attrs.get("fail_reason", "") for t in extra)
    # the storage's password is in no file the package wrote
    password = storage.split("@")[0].rsplit(":", 1)[-1] if "@" in storage else None
    if password:
        for path in tmp_path.rglob("*"):
            if path.is_file() and path.suffix != ".db":
                assert password not in path.read_text(errors="ignore"), path
        assert password not in str(study.user_attrs)


def _wait_for_running(storage, name, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            study = optuna.load_study(study_name=name, storage=storage)
            running = [t for t in study.trials if t.state == TrialState.RUNNING]
            if running:
                return running[0]
        except KeyError:
            pass
        time.sleep(0.5)
    raise AssertionError("no trial started")


def test_killed_worker_trial_is_failed_and_retried(storage, tmp_path):
    name = f"kill-{uuid.uuid4().hex[:8]}"
    # a long trial, killed while it runs
    victim = _worker(storage, name, tmp_path, 50_000, "--n-trials", "1", "--max-total-trials", "2")
    killed = _wait_for_running(storage, name)
    time.sleep(2.0)  # let it sample its parameters and start training
    victim.send_signal(signal.SIGKILL)
    victim.wait(timeout=30)
    time.sleep(4.0)  # longer than the grace period: the killed trial's heartbeat is stale
    # the next worker, with a short budget per trial: fails the stale trial, retries it, finishes the study
    nxt = _worker(storage, name, tmp_path, 200, "--n-trials", "3", "--max-total-trials", "2")
    output = nxt.communicate(timeout=600)[0]
    assert nxt.returncode == 0, output
    study = optuna.load_study(study_name=name, storage=storage)
    by_number = {t.number: t for t in study.trials}
    assert by_number[killed.number].state == TrialState.FAIL
    assert not [t for t in study.trials if t.state == TrialState.RUNNING]
    retries = [t for t in study.trials if t.user_attrs.get("retry_of") == killed.number]
    # the same parameters (as stored for the killed trial: it had sampled them before it died)
    assert len(retries) == 1 and by_number[killed.number].params
    assert retries[0].params == by_number[killed.number].params
    assert "heartbeats" in retries[0].user_attrs["retry_reason"]
    done = [t for t in study.trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    assert len(done) == 2  # the budget counts the retry, not the killed trial
    # re-running the same command resumes the study: the budget is spent, nothing more runs
    again = _worker(storage, name, tmp_path, 200, "--n-trials", "3", "--max-total-trials", "2")
    assert again.communicate(timeout=600)[0] is not None and again.returncode == 0
    assert len(optuna.load_study(study_name=name, storage=storage).trials) == len(study.trials)


def test_rl_zoo3_entry_point_trains_the_package_algorithms(tmp_path):
    """After ``import sb3_maxent.zoo``, rl_zoo3's own train script knows the package's zoo keys."""
    from sb3_maxent import SACD
    from sb3_maxent.zoo.hyperparams import CONFIG_DIR

    code = "import sb3_maxent.zoo; from rl_zoo3.train import train; train()"
    args = ["--algo", "sacd", "--env", "CartPole-v1", "-n", "200", "--conf-file", str(CONFIG_DIR / "sacd.yml"),
            "-f", str(tmp_path), "--eval-freq", "-1", "--hyperparams", "learning_starts:50"]  # fmt: skip
    result = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    (model_path,) = tmp_path.glob("sacd/CartPole-v1_1/CartPole-v1.zip")
    assert SACD.load(model_path).num_timesteps >= 200


def test_sampled_net_arch_is_merged_into_the_entrys_policy_kwargs(tmp_path):
    conf = tmp_path / "conf.yml"
    conf.write_text("Pendulum-v1:\n  n_timesteps: 200\n  learning_starts: 50\n  policy_kwargs: {log_std_init: -2.0}\n")
    logs = str(tmp_path / "logs")
    assert main(["tune", "--algo", "maxent_sac", "--env", "Pendulum-v1", "--conf-file", str(conf), "--n-trials", "1",
                 "-f", logs, *TINY, "--fix-params", "train_freq:8"]) == 0  # fmt: skip
    assert (
        main(["export", "--algo", "maxent_sac", "--env", "Pendulum-v1", "-f", logs, "-o", str(tmp_path / "t.yml")]) == 0
    )
    policy_kwargs = load_hyperparams("maxent_sac", "Pendulum-v1", conf_file=tmp_path / "t.yml")["policy_kwargs"]
    assert policy_kwargs["log_std_init"] == -2.0 and policy_kwargs["net_arch"] in ([64, 64], [256, 256], [400, 300])


def test_n_jobs_runs_worker_processes(tmp_path):
    logs = str(tmp_path / "logs")
    assert main(["tune", "--algo", "soft_dqn", "--env", "CartPole-v1", "-n", "200", "--n-trials", "1", "--n-jobs", "2",
                 "-f", logs, *TINY, "--hyperparams", "learning_starts:50"]) == 0  # fmt: skip
    study = optuna.load_study(
        study_name="soft_dqn-CartPole-v1", storage=f"sqlite:///{tmp_path / 'logs/soft_dqn/optuna.db'}"
    )
    assert len(study.trials) == 2 and all(t.state == TrialState.COMPLETE for t in study.trials)
    assert len({tuple(sorted(t.params.items())) for t in study.trials}) == 2


def test_fix_params_hold_part_of_the_space(tmp_path):
    logs = str(tmp_path / "logs")
    fixed = ["--fix-params", "entropy:tsallis", "ent_coef_mode:auto"]
    assert main(["tune", "--algo", "sacd", "--env", "CartPole-v1", "-n", "200", "--n-trials", "2", "-f", logs, *TINY,
                 *fixed, "--hyperparams", "learning_starts:50"]) == 0  # fmt: skip
    db = tmp_path / "logs" / "sacd" / "optuna.db"
    study = optuna.load_study(study_name="sacd-CartPole-v1", storage=f"sqlite:///{db}")
    assert all(t.params["entropy"] == "tsallis" and t.params["ent_coef_mode"] == "auto" for t in study.trials)
    assert all("entropic_index" in t.params for t in study.trials)  # the conditional parameter is sampled


def test_export_keeps_activation_names_of_the_entry(tmp_path):
    import torch as th

    conf = tmp_path / "conf.yml"
    conf.write_text(
        'CartPole-v1:\n  n_timesteps: 200\n  learning_starts: 50\n  policy_kwargs: "dict(activation_fn=nn.Tanh)"\n'
    )
    logs = str(tmp_path / "logs")
    assert main(["tune", "--algo", "sacd", "--env", "CartPole-v1", "--conf-file", str(conf), "--n-trials", "1",
                 "-f", logs, *TINY]) == 0  # fmt: skip
    out = str(tmp_path / "t.yml")
    assert main(["export", "--algo", "sacd", "--env", "CartPole-v1", "-f", logs, "-o", out]) == 0
    assert "activation_fn=nn.Tanh" in (tmp_path / "t.yml").read_text()
    policy_kwargs = load_hyperparams("sacd", "CartPole-v1", conf_file=out)["policy_kwargs"]
    assert policy_kwargs["activation_fn"] is th.nn.Tanh and policy_kwargs["net_arch"] in (
        [64, 64],
        [256, 256],
        [400, 300],
    )


@pytest.mark.parametrize(
    "n_evaluations, n_timesteps, n_envs, learning_starts, warmup",
    [
        (5, 50_000, 1, 10_000, 2),  # evaluation 1 is at learning_starts: the random policy
        (5, 50_000, 1, 0, 1),  # rl_zoo3's n_evaluations // 3
        (10, 50_000, 1, 10_000, 3),  # evaluations 1 and 2 before learning; rl_zoo3's 3 is as late
        (20, 1_000_000, 1, 100, 6),
        (5, 50_000, 4, 10_000, 2),  # 2500 calls of 4 envs between evaluations
        (5, 50_000, 1, 60_000, 7),  # learning starts after the last evaluation: never pruned
    ],
)
def test_the_median_pruner_waits_for_learning_to_start(n_evaluations, n_timesteps, n_envs, learning_starts, warmup):
    from types import SimpleNamespace

    from sb3_maxent.zoo.exp_manager import pruning_warmup

    assert pruning_warmup(n_evaluations, n_timesteps, n_envs, learning_starts) == warmup
    manager = SimpleNamespace(n_startup_trials=10, n_evaluations=n_evaluations, n_timesteps=n_timesteps,
                              n_envs=n_envs, _hyperparams={"learning_starts": learning_starts})  # fmt: skip
    pruner = MaxEntExperimentManager._create_pruner(manager, "median")
    assert isinstance(pruner, optuna.pruners.MedianPruner) and pruner._n_warmup_steps == warmup
    # optuna prunes at report k only from k = n_warmup_steps on
    study = optuna.create_study(direction="maximize", pruner=pruner)
    for value in (10.0, 20.0):  # two finished trials set the median
        trial = study.ask()
        for step in range(1, n_evaluations + 1):
            trial.report(value, step)
        study.tell(trial, value)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=0, n_warmup_steps=warmup)
    study.pruner = pruner
    trial = study.ask()
    pruned_at = None
    for step in range(1, n_evaluations + 1):
        trial.report(0.0, step)  # below the median at every evaluation
        if trial.should_prune():
            pruned_at = step
            break
    assert pruned_at == (warmup if warmup <= n_evaluations else None)
