"""The sb3-maxent command and the data-only config reader."""

import subprocess
import sys

import pytest

from sb3_maxent import SACD, EREReplayBuffer, MaxEntSAC
from sb3_maxent.cli import main
from sb3_maxent.zoo.hyperparams import ConfigError, load_hyperparams, parse_literal


def test_parse_literal_reads_data():
    assert parse_literal("dict(net_arch=[64, 64], n_critics=3)") == {"net_arch": [64, 64], "n_critics": 3}
    assert parse_literal("{'a': (1, -2.5e-3)}") == {"a": (1, -0.0025)}
    assert parse_literal("1e-3") == 0.001
    import torch as th

    kwargs = parse_literal("dict(activation_fn=nn.ReLU, optimizer_class=th.optim.AdamW, net_arch=[8])")
    assert kwargs == {"activation_fn": th.nn.ReLU, "optimizer_class": th.optim.AdamW, "net_arch": [8]}
    assert parse_literal("torch.nn.Tanh") is th.nn.Tanh


@pytest.mark.parametrize(
    "code",
    [
        "__import__('os').system('touch /tmp/pwned')",
        "dict(a=open('x'))",
        "nn.Module",
        "os.system",
        "nn.ReLU()",
        "lambda: 1",
        "[x for x in ()]",
    ],
)
def test_parse_literal_refuses_code(code):
    with pytest.raises(ConfigError, match=r"not allowed|not a literal"):
        parse_literal(code)


def test_load_hyperparams(tmp_path):
    hyperparams = load_hyperparams("sacd", "CartPole-v1")
    assert hyperparams["n_timesteps"] == 50_000 and isinstance(hyperparams["n_timesteps"], int)
    assert hyperparams["policy_kwargs"] == {"net_arch": [64, 64]}
    assert load_hyperparams("sacd", "SomeOtherEnv-v0")["n_timesteps"] == 100_000  # the default entry
    config = tmp_path / "conf.yml"
    config.write_text('CartPole-v1:\n  policy_kwargs: "dict(net_arch=[8])"\n  learning_rate: 1e-3\n')
    assert load_hyperparams("sacd", "CartPole-v1", conf_file=config) == {
        "policy_kwargs": {"net_arch": [8]},
        "learning_rate": 0.001,
    }
    with pytest.raises(ConfigError, match="no entry"):
        load_hyperparams("sacd", "Acrobot-v1", conf_file=config)
    with pytest.raises(ConfigError, match="no hyperparameter file"):
        load_hyperparams("nope", "CartPole-v1")
    config.write_text("CartPole-v1:\n  batch_size: 32\n  batch_size: 64\n")
    with pytest.raises(ConfigError, match="duplicate key 'batch_size'"):
        load_hyperparams("sacd", "CartPole-v1", conf_file=config)
    config.write_text("CartPole-v1:\n  policy_kwargs: \"dict(activation_fn=__import__('os'))\"\n")
    with pytest.raises(ConfigError, match="not allowed"):
        load_hyperparams("sacd", "CartPole-v1", conf_file=config)


def test_train_saves_and_evaluates(tmp_path, capsys):
    args = ["train", "--algo", "sacd", "--env", "CartPole-v1", "-n", "300", "-f", str(tmp_path), "--seed", "0"]
    overrides = ["--hyperparams", "learning_starts:100", "ent_coef:lin_0.5_0.05", "policy_kwargs:dict(net_arch=[8])"]
    assert main([*args, "--eval-episodes", "2", *overrides]) == 0
    out = capsys.readouterr().out
    assert "Evaluation over 2 deterministic episodes: mean return" in out
    path = tmp_path / "sacd" / "CartPole-v1_1" / "CartPole-v1.zip"
    model = SACD.load(path)
    assert model.ent_coef == "lin_0.5_0.05" and model.num_timesteps == 300
    assert model.policy.net_arch == [8]
    # config.yml is plain YAML (no Python tags) and a ready conf file for the same env
    saved = load_hyperparams("sacd", "CartPole-v1", conf_file=path.parent / "CartPole-v1" / "config.yml")
    assert saved["learning_starts"] == 100 and saved["policy_kwargs"] == {"net_arch": [8]}
    assert main([*args, "--eval-episodes", "0", *overrides]) == 0  # a second run gets the next folder
    assert (tmp_path / "sacd" / "CartPole-v1_2" / "CartPole-v1.zip").is_file()


def test_train_maxent_sac_with_ere_and_normalize(tmp_path):
    args = ["train", "--algo", "maxent_sac", "--env", "Pendulum-v1", "-n", "200", "-f", str(tmp_path), "--seed", "1"]
    overrides = [
        "replay_buffer_class:EREReplayBuffer",
        "replay_buffer_kwargs:dict(c_min=50)",
        "learning_rate:lin_1e-3",
        "learning_starts:100",
        "normalize:dict(norm_obs=True,norm_reward=False)",
        "policy_kwargs:dict(net_arch=[8])",
    ]
    assert main([*args, "--eval-episodes", "1", "--hyperparams", *overrides]) == 0
    folder = tmp_path / "maxent_sac" / "Pendulum-v1_1"
    assert (folder / "Pendulum-v1" / "vecnormalize.pkl").is_file()  # rl_zoo3's layout
    model = MaxEntSAC.load(folder / "Pendulum-v1.zip")
    assert model.replay_buffer_class is EREReplayBuffer
    assert model.lr_schedule(0.5) == pytest.approx(5e-4)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--algo", "nope", "--env", "CartPole-v1"], "unknown --algo"),
        (["--algo", "sacd", "--env", "NoSuchEnv-v9"], "unknown --env"),
        (["--algo", "sacd", "--env", "CartPole-v1", "--hyperparams", "ent_coef:sometimes"], "ent_coef"),
        (["--algo", "sacd", "--env", "CartPole-v1", "--hyperparams", "learning_rate"], "key:value"),
        (["--algo", "sacd", "--env", "CartPole-v1", "--hyperparams", "not_a_parameter:1"], "not_a_parameter"),
        (["--algo", "sacd", "--env", "CartPole-v1", "--conf-file", "missing.yml"], "no hyperparameter file"),
        (["--algo", "sacd", "--env", "CartPole-v1", "--hyperparams", "replay_buffer_class:os.system"], "not one of"),
    ],
)
def test_bad_input_exits_2_with_one_line(extra, message, tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "sb3_maxent.cli", "train", "-f", str(tmp_path), *extra],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_unknown_key_suggests_the_closest(tmp_path):
    from sb3_maxent import SACD
    from sb3_maxent.zoo.hyperparams import check_keys

    with pytest.raises(
        ConfigError, match="unknown hyperparameter 'learnig_rate' for SACD; did you mean 'learning_rate'"
    ):
        check_keys(SACD, {"learnig_rate": 1e-3})
    check_keys(SACD, {"learning_rate": 1e-3, "n_timesteps": 10, "frame_stack": 4})  # zoo keys are accepted


def test_train_with_an_activation_name_saves_data(tmp_path):
    import torch as th

    args = ["train", "--algo", "sacd", "--env", "CartPole-v1", "-n", "100", "-f", str(tmp_path), "--eval-episodes", "0"]
    assert (
        main([*args, "--hyperparams", "learning_starts:50", "policy_kwargs:dict(net_arch=[8],activation_fn=nn.Tanh)"])
        == 0
    )
    run = tmp_path / "sacd" / "CartPole-v1_1"
    assert SACD.load(run / "CartPole-v1.zip").policy.activation_fn is th.nn.Tanh
    saved = load_hyperparams("sacd", "CartPole-v1", conf_file=run / "CartPole-v1" / "config.yml")
    assert saved["policy_kwargs"]["activation_fn"] is th.nn.Tanh  # saved as the text, read back through the allow-list


def test_literal_text_is_the_inverse_of_parse_literal():
    import torch as th

    from sb3_maxent.zoo.hyperparams import literal_text

    value = {"activation_fn": th.nn.ReLU, "net_arch": [64, 64], "optimizer_class": th.optim.AdamW, "t": (1,)}
    assert parse_literal(literal_text(value)) == value
    with pytest.raises(ConfigError, match="neither data nor an allow-listed name"):
        literal_text({"f": print})


def test_a_reader_that_goes_away_stops_the_command_quietly(tmp_path, run_into_a_gone_reader):
    # `sb3-maxent gridworld | head -1` otherwise ends in a BrokenPipeError traceback or an "Exception ignored" line.
    args = ["sb3_maxent.cli", "gridworld", "--episodes", "5", "--size", "4", "--out", str(tmp_path / "g.png")]
    result = run_into_a_gone_reader(args, timeout=120)
    assert result.returncode == 1
    assert result.stderr == b""
    assert (tmp_path / "g.png").stat().st_size > 0  # the work was done before the output failed
