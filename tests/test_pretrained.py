"""Every shipped agent loads through the checksum and the safe loader, and scores what its index says."""

import json
import shutil

import pytest

from sb3_maxent import pretrained
from sb3_maxent.cli import main
from sb3_maxent.common.serialization import ModelLoadError

AGENTS = pretrained.available()


def test_agents_are_shipped():
    assert ("sacd", "CartPole-v1") in AGENTS
    for algo, env_id in AGENTS:
        folder = pretrained.agent_folder(algo, env_id)
        for name in ("config.yml", "command.txt", "versions.json", "results.json", "README.md"):
            assert (folder / name).is_file(), (algo, env_id, name)


@pytest.mark.parametrize("algo, env_id", AGENTS)
def test_shipped_agent_scores_its_expected_return(algo, env_id):
    info = pretrained.entry(algo, env_id)
    mean, _ = pretrained.evaluate(algo, env_id)
    assert abs(mean - info["expected_return"]) <= info["tolerance"], (mean, info["expected_return"])


def test_one_line_load_and_enjoy(capsys):
    model = pretrained.load("sacd", "CartPole-v1")
    assert type(model).__name__ == "SACD"
    assert main(["enjoy", "--algo", "sacd", "--env", "CartPole-v1", "--pretrained", "--no-render", "-n", "600"]) == 0
    assert "Mean return" in capsys.readouterr().out


def test_unknown_agent_is_a_clear_error():
    with pytest.raises(KeyError, match="no pretrained sacd agent for Acrobot-v9; shipped:"):
        pretrained.load("sacd", "Acrobot-v9")


def test_tampered_model_fails_its_checksum(tmp_path, monkeypatch):
    shutil.copytree(pretrained.AGENTS_DIR, tmp_path / "agents")
    monkeypatch.setattr(pretrained, "AGENTS_DIR", tmp_path / "agents")
    info = pretrained.entry("sacd", "CartPole-v1")
    path = tmp_path / "agents" / info["folder"] / info["model"]
    data = bytearray(path.read_bytes())
    data[-100] ^= 0x01
    path.write_bytes(bytes(data))
    with pytest.raises(ModelLoadError, match="does not match the index"):
        pretrained.load("sacd", "CartPole-v1")


def test_package_writes_the_hub_layout(tmp_path):
    out = tmp_path / "hub"
    assert main(["package", "--algo", "sacd", "--env", "CartPole-v1", "-o", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"sacd-CartPole-v1.zip", "config.yml", "env_kwargs.yml", "results.json", "README.md"} <= names
    card = (out / "README.md").read_text()
    assert card.startswith("---\nlibrary_name: stable-baselines3") and "mean_reward" in card
    assert json.loads((out / "results.json").read_text())["n_eval_episodes"] == 10


def test_build_writes_an_agent_that_meets_its_own_index(tmp_path, monkeypatch):
    from sb3_maxent.pretrained.build import build

    monkeypatch.setattr(pretrained, "AGENTS_DIR", tmp_path / "agents")
    monkeypatch.setattr(pretrained, "INDEX_FILE", tmp_path / "index.json")
    info = build("sacd", "CartPole-v1", 0, ["n_timesteps:200", "learning_starts:50"], eval_episodes=2, eval_seed=7)
    assert pretrained.available() == [("sacd", "CartPole-v1")]
    assert pretrained.index()["sacd/CartPole-v1"] == info and info["n_timesteps"] == 200
    folder = pretrained.agent_folder("sacd", "CartPole-v1")
    assert info["sha256"] == pretrained.sha256(folder / info["model"])
    assert {"README.md", "command.txt", "config.yml", "results.json", "versions.json"} <= {
        p.name for p in folder.iterdir()
    }
    mean, _ = pretrained.evaluate("sacd", "CartPole-v1")
    assert abs(mean - info["expected_return"]) <= info["tolerance"]


@pytest.mark.parametrize("algo, env_id", AGENTS)
def test_recorded_command_pastes_into_a_shell(algo, env_id):
    """command.txt is quoted for a shell: split the way a shell splits it, it parses as the train command."""
    import shlex

    from sb3_maxent.cli import make_parser

    command = (pretrained.agent_folder(algo, env_id) / "command.txt").read_text().strip()
    assert command == pretrained.entry(algo, env_id)["command"]
    argv = shlex.split(command)
    # a shell reads ( ) ; | & < > outside quotes as operators, not as part of a word
    lexer = shlex.shlex(command, posix=True, punctuation_chars=True)
    lexer.whitespace_split = True
    assert list(lexer) == argv, "an unquoted shell operator in the command"
    assert argv[0] == "sb3-maxent"
    args = make_parser().parse_args(argv[1:])
    assert (args.algo, args.env) == (algo, env_id)
