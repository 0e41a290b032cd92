"""rl_zoo3 2.9's train, tune and enjoy flags on ``sb3-maxent``: each added flag does what the zoo's does."""

import csv

import numpy as np
import optuna
import pytest
import torch as th

from sb3_maxent import SACD
from sb3_maxent.cli import main, make_parser
from sb3_maxent.zoo.agents import AgentNotFoundError, checkpoint_file

th.set_num_threads(1)
TINY = ["--hyperparams", "learning_starts:50", "policy_kwargs:dict(net_arch=[8])", "buffer_size:1000"]


def _train(tmp_path, *extra, steps=200):
    args = ["train", "--algo", "sacd", "--env", "CartPole-v1", "-n", str(steps), "-f", str(tmp_path), "--seed", "0"]
    return main([*args, "--eval-episodes", "1", *extra])


def test_short_spellings_are_the_zoos():
    parser = make_parser()
    short = parser.parse_args(["train", "--algo", "sacd", "--env", "CartPole-v1", "-params", "gamma:0.9", "-conf", "c"])
    long = parser.parse_args(
        ["train", "--algo", "sacd", "--env", "CartPole-v1", "--hyperparams", "gamma:0.9", "--conf-file", "c"]
    )
    assert (short.hyperparams, short.conf_file) == (long.hyperparams, long.conf_file) == (["gamma:0.9"], "c")
    assert parser.parse_args(["train", "--algo", "sacd", "--env", "E", "--truncate-last-trajectory", "false"])
    with pytest.raises(SystemExit):
        parser.parse_args(["train", "--algo", "sacd", "--env", "E", "--truncate-last-trajectory", "maybe"])


def test_save_replay_buffer_env_kwargs_and_uuid(tmp_path):
    extra = ["--save-replay-buffer", "--env-kwargs", "max_episode_steps:20", "-uuid", *TINY]
    assert _train(tmp_path, *extra) == 0
    (run,) = (tmp_path / "sacd").iterdir()
    assert run.name.startswith("CartPole-v1_1_") and len(run.name) > len("CartPole-v1_1_") + 30  # the uuid
    assert (run / "replay_buffer.pkl").is_file()
    SACD.load(run / "CartPole-v1.zip").load_replay_buffer(run / "replay_buffer.pkl")  # the safe loader reads it
    with open(run / "0.monitor.csv") as file:
        rows = list(csv.DictReader(line for line in file if not line.startswith("#")))
    assert rows and max(int(row["l"]) for row in rows) <= 20  # episodes cut by the env kwargs


def test_eval_env_kwargs_reach_the_evaluation_env(tmp_path):
    extra = ["--eval-freq", "100", "--eval-env-kwargs", "max_episode_steps:7", *TINY]
    assert _train(tmp_path, *extra) == 0
    (run,) = (tmp_path / "sacd").iterdir()
    lengths = np.load(run / "evaluations.npz")["ep_lengths"]
    assert lengths.size and lengths.max() <= 7


def test_gym_packages_and_module_env_ids(tmp_path, capsys):
    grid = "sb3_maxent/GridWorld-v0"
    extra = ["--algo", "sacd", "-n", "100", "-f", str(tmp_path), "--eval-episodes", "0", *TINY]
    assert main(["train", "--env", f"sb3_maxent.envs:{grid}", *extra]) == 0
    assert (tmp_path / "sacd" / f"{grid}_1").is_dir() or list((tmp_path / "sacd").rglob("*.zip"))
    assert main(["train", "--env", grid, "--gym-packages", "sb3_maxent.envs", *extra]) == 0
    capsys.readouterr()
    assert main(["train", "--env", grid, "--gym-packages", "no_such_module_xyz", *extra]) == 2
    assert "--gym-packages 'no_such_module_xyz' cannot be imported" in capsys.readouterr().err


def test_checkpoints_load_in_enjoy(tmp_path, capsys):
    assert _train(tmp_path, "--save-freq", "100", *TINY, steps=300) == 0
    run = tmp_path / "sacd" / "CartPole-v1_1"
    assert checkpoint_file(run, step=200) == run / "rl_model_200_steps.zip"
    assert checkpoint_file(run, last=True) == run / "rl_model_300_steps.zip"
    assert checkpoint_file(run) is None
    with pytest.raises(AgentNotFoundError, match=r"no checkpoint rl_model_7_steps\.zip"):
        checkpoint_file(run, step=7)
    enjoy = ["enjoy", "--algo", "sacd", "--env", "CartPole-v1", "-f", str(tmp_path), "--no-render", "-n", "50"]
    assert main([*enjoy, "--load-checkpoint", "100"]) == 0
    assert main([*enjoy, "--load-last-checkpoint"]) == 0
    capsys.readouterr()
    assert main([*enjoy, "--load-checkpoint", "7"]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def test_tune_optimization_log_path_and_train_from_a_trial(tmp_path):
    logs = tmp_path / "opt"
    tune = ["tune", "--algo", "sacd", "--env", "CartPole-v1", "-n", "200", "-f", str(tmp_path), "--n-trials", "1"]
    tune += ["--n-evaluations", "1", "--eval-episodes", "1", "--optimization-log-path", str(logs), "--no-optim-plots"]
    assert main([*tune, "--seed", "0", *TINY]) == 0
    assert (logs / "trial_0" / "best_model.zip").is_file()
    storage = f"sqlite:///{tmp_path / 'sacd' / 'optuna.db'}"
    trial = optuna.load_study(study_name="sacd-CartPole-v1", storage=storage).trials[0]
    assert _train(tmp_path, "--storage", storage, "--study-name", "sacd-CartPole-v1", "--trial-id", "0", *TINY) == 0
    model = SACD.load(tmp_path / "sacd" / "CartPole-v1_1" / "CartPole-v1.zip")
    assert model.learning_rate == pytest.approx(trial.params["learning_rate"])


def test_rl_zoo3_commands_import_in_the_installed_environment():
    """rl_zoo3's enjoy, record_video and cli import modules rl_zoo3 does not declare (requests): the package does."""
    import importlib

    for module in ("rl_zoo3.enjoy", "rl_zoo3.record_video", "rl_zoo3.cli", "rl_zoo3.train"):
        importlib.import_module(module)


def test_precision_and_cuda_graph_are_zoo_hyperparameters(tmp_path):
    """``--hyperparams precision:bf16 cuda_graph:True`` (or the same keys in a config) reach the model and its
    saved file."""
    hyperparams = [*TINY[1:], "precision:bf16", "cuda_graph:True"]
    assert _train(tmp_path, "--hyperparams", *hyperparams) == 0
    (path,) = tmp_path.glob("sacd/CartPole-v1_1/CartPole-v1.zip")
    loaded = SACD.load(path)
    assert loaded.precision == "bf16" and loaded.cuda_graph is True
    assert _train(tmp_path, "--hyperparams", *TINY[1:], "precision:fp16") == 2  # a clear error, exit 2
