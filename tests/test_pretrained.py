"""Every shipped agent loads through the checksum and the safe loader, and scores what its index says."""

import json
import shutil
from pathlib import Path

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
    assert main(["package", "--algo", "sacd", "--env", "CartPole-v1", "--pretrained", "-o", str(out), "-n", "20"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"sacd-CartPole-v1.zip", "config.yml", "env_kwargs.yml", "results.json", "README.md"} <= names
    card = (out / "README.md").read_text()
    assert card.startswith("---\nlibrary_name: stable-baselines3") and "mean_reward" in card
    results = json.loads((out / "results.json").read_text())
    info = pretrained.entry("sacd", "CartPole-v1")
    assert results["n_eval_episodes"] == info["eval_episodes"] and results["eval_seed"] == info["eval_seed"]
    assert abs(results["mean_reward"] - info["expected_return"]) <= info["tolerance"]
    model = pretrained.load_folder(out, seed=info["eval_seed"])  # the folder loads back, as the shipped one does
    assert pretrained.mean_return(model, model.get_env(), 2)[0] == pytest.approx(results["mean_reward"])


def _front_matter(card):
    import yaml

    assert card.startswith("---\n")
    return yaml.safe_load(card.split("---\n")[1])


def test_package_writes_a_run_of_ones_own_in_the_hub_layout_and_load_folder_loads_it(tmp_path, capsys):
    """rl_zoo3's push_to_hub for a run of the user's: every file it and huggingface_sb3 write, and load_folder gives
    the model back in the env of the run (its env kwargs: Sutton & Barto's reward, returns <= 0)."""
    import zipfile

    import cv2
    import yaml

    logs, out = str(tmp_path / "logs"), tmp_path / "hub"
    train = ["train", "--algo", "sacd", "--env", "CartPole-v1", "-n", "300", "-f", logs, "--eval-episodes", "0"]
    tiny = ["--hyperparams", "learning_starts:50", "policy_kwargs:dict(net_arch=[8])", "buffer_size:1000"]
    assert main([*train, "--eval-freq", "100", "--env-kwargs", "sutton_barto_reward:True", *tiny]) == 0
    package = ["package", "--algo", "sacd", "--env", "CartPole-v1", "-f", logs, "--exp-id", "1", "-o", str(out)]
    assert main([*package, "-n", "40", "--eval-episodes", "3"]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {
        "sacd-CartPole-v1.zip",
        "sacd-CartPole-v1",
        "config.yml",
        "env_kwargs.yml",
        "args.yml",
        "results.json",
        "replay.mp4",
        "train_eval_metrics.zip",
        "README.md",
    }  # fmt: skip (no vec_normalize.pkl: the run does not normalize)
    assert {"data", "policy.pth", "pytorch_variables.pth"} <= {p.name for p in (out / "sacd-CartPole-v1").iterdir()}
    assert yaml.safe_load((out / "env_kwargs.yml").read_text()) == {"sutton_barto_reward": True}
    assert yaml.safe_load((out / "args.yml").read_text())["env_kwargs"] == {"sutton_barto_reward": True}
    assert yaml.safe_load((out / "config.yml").read_text())["CartPole-v1"]["learning_starts"] == 50
    results = json.loads((out / "results.json").read_text())
    assert set(results) >= {"mean_reward", "std_reward", "is_deterministic", "n_eval_episodes", "eval_datetime"}
    assert results["n_eval_episodes"] == 3 and results["is_deterministic"] is True and results["mean_reward"] <= 0
    with zipfile.ZipFile(out / "train_eval_metrics.zip") as archive:
        assert set(archive.namelist()) == {"evaluations.npz", "0.monitor.csv"}
    capture = cv2.VideoCapture(str(out / "replay.mp4"))
    frames = 0
    while capture.read()[0]:
        frames += 1
    capture.release()
    assert frames >= 40
    metadata = _front_matter((out / "README.md").read_text())
    assert metadata["library_name"] == "stable-baselines3" and "CartPole-v1" in metadata["tags"]
    (metric,) = metadata["model-index"][0]["results"][0]["metrics"]
    assert metric["type"] == "mean_reward" and metric["value"] == f"{results['mean_reward']:.2f} +/- 0.00"
    model = pretrained.load_folder(out, seed=0)
    returns, _ = pretrained.mean_return(model, model.get_env(), 2)
    assert type(model).__name__ == "SACD" and returns <= 0  # the run's env kwargs, from env_kwargs.yml


def test_package_keeps_the_statistics_and_goes_on_without_a_video_tool(tmp_path, capsys, monkeypatch):
    """A normalizing run's vec_normalize.pkl is packaged and loads back frozen; without moviepy there is one line
    saying so, and every other file."""
    from stable_baselines3.common.vec_env import VecNormalize

    from sb3_maxent.zoo import agents

    logs, out = str(tmp_path / "logs"), tmp_path / "hub"
    train = ["train", "--algo", "maxent_sac", "--env", "Pendulum-v1", "-n", "200", "-f", logs, "--eval-episodes", "0"]
    assert main([*train, "--hyperparams", "learning_starts:50", "normalize:True", "buffer_size:1000"]) == 0

    def no_moviepy(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'moviepy'")

    monkeypatch.setattr(agents, "record_video", no_moviepy)
    capsys.readouterr()
    assert main(["package", "--algo", "maxent_sac", "--env", "Pendulum-v1", "-f", logs, "-o", str(out),
                 "--eval-episodes", "1"]) == 0  # fmt: skip
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith("sb3-maxent package: warning: no replay.mp4") and "moviepy" in line
    assert (out / "vec_normalize.pkl").is_file() and not (out / "replay.mp4").exists()
    env = pretrained.load_folder(out).get_env()
    assert isinstance(env, VecNormalize) and env.training is False and env.norm_reward is False


def test_hub_writes_never_follow_a_link(tmp_path):
    import zipfile

    from sb3_maxent.pretrained import hub

    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (tmp_path / "link.yml").symlink_to(victim)
    with pytest.raises(hub.HubWriteError, match="symbolic link"):
        hub.write_file(tmp_path / "link.yml", b"overwritten")
    (tmp_path / "dir").symlink_to(tmp_path / "elsewhere", target_is_directory=True)
    with pytest.raises(hub.HubWriteError, match="symbolic link"):
        hub.write_file(tmp_path / "dir" / "file", b"x")
    evil = tmp_path / "evil.zip"
    with zipfile.ZipFile(evil, "w") as archive:
        archive.writestr("../escaped.txt", "x")
    with pytest.raises(hub.HubWriteError, match="would leave"):
        hub.unzip_model(evil, tmp_path / "unzipped")
    assert victim.read_text() == "precious\n" and not (tmp_path / "escaped.txt").exists()


def test_build_writes_an_agent_that_meets_its_own_index(tmp_path, monkeypatch):
    from benchmarks.pretrained_build import build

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


def test_a_zoo_runs_kept_model_ships_as_its_entrys_agent(tmp_path, monkeypatch):
    """A finished run of a keep_model variant keeps its final model beside its CSV; --from-run ships that very file
    (no second training) with the runner's command, the entry at the run's budget, and the index's evaluation."""
    from dataclasses import replace

    from benchmarks import run
    from benchmarks.pretrained_build import build_from_run
    from benchmarks.pretrained_build import main as build_main
    from benchmarks.suites import SUITES

    zoo = SUITES["zoo"]
    small = replace(zoo, tasks={"Pendulum-v1": 300}, seeds={"Pendulum-v1": [0]}, parts=[["sac_per_ere"]])
    monkeypatch.setitem(SUITES, "zoo", small)
    out = tmp_path / "results"
    argv = ["--suite", "zoo", "--variants", "sac_per_ere", "--eval-freq", "150", "--eval-episodes", "1"]
    assert run.main([*argv, "--out", str(out)]) == 0
    csv_path = out / "Pendulum-v1" / "sac_per_ere" / "seed0_300.csv"
    kept = run.model_file(run.Job("zoo", "sac_per_ere", "Pendulum-v1", 0, 300), out)
    assert csv_path.is_file() and kept == csv_path.with_suffix(".zip") and kept.is_file()
    monkeypatch.setattr(pretrained, "AGENTS_DIR", tmp_path / "agents")
    monkeypatch.setattr(pretrained, "INDEX_FILE", tmp_path / "index.json")
    info = build_from_run(csv_path, eval_episodes=2, eval_seed=7)
    assert pretrained.available() == [("sac_per_ere", "Pendulum-v1")] and info["class"] == "MaxEntSAC"
    folder = pretrained.agent_folder("sac_per_ere", "Pendulum-v1")
    assert info["sha256"] == pretrained.sha256(kept) == pretrained.sha256(folder / info["model"])
    assert info["n_timesteps"] == 300 and info["seed"] == 0
    _check_command(info["command"], "sac_per_ere", "Pendulum-v1")
    assert (folder / "command.txt").read_text().strip() == info["command"]
    model = pretrained.load("sac_per_ere", "Pendulum-v1")
    assert type(model.replay_buffer).__name__ == "PrioritizedEREReplayBuffer"
    mean, _ = pretrained.evaluate("sac_per_ere", "Pendulum-v1")
    assert abs(mean - info["expected_return"]) <= info["tolerance"]
    record = json.loads(run.run_record(run.Job("zoo", "sac_per_ere", "Pendulum-v1", 0, 300), out).read_text())
    job_fields = {"suite": "zoo", "variant": "sac_per_ere", "env_id": "Pendulum-v1", "seed": 0, "steps": 300}
    assert record == {**job_fields, "eval_freq": 150, "eval_episodes": 1}

    # each refusal is one line and leaves the shipped agent and the index as they were
    shipped = (pretrained.INDEX_FILE.read_text(), pretrained.sha256(folder / info["model"]))

    def refused(match, path=csv_path):
        with pytest.raises(SystemExit, match=match):
            build_from_run(path, eval_episodes=2, eval_seed=7)
        assert (pretrained.INDEX_FILE.read_text(), pretrained.sha256(folder / info["model"])) == shipped

    no_model = replace(small.variants["sac_per_ere"], keep_model=False)
    monkeypatch.setitem(SUITES, "zoo", replace(small, variants={"sac_per_ere": no_model}))
    refused("keeps no model")
    monkeypatch.setitem(SUITES, "zoo", small)
    record_path = csv_path.with_suffix(".json")
    for forged in ({**record, "seed": 1}, {**record, "env_id": "../../agents"}, {**record, "steps": "300"}, [1]):
        record_path.write_text(json.dumps(forged))
        refused("another run" if forged == {**record, "seed": 1} else "not a finished run with a kept model")
    record_path.write_text(json.dumps(record))
    other = csv_path.with_name("seed1_300.csv")
    shutil.copy(csv_path, other)  # a CSV without its record
    refused("not a finished run with a kept model and its record", other)
    (out / "empty.csv").write_text("")
    for name in ("empty.csv", "absent.csv"):
        refused("not a finished run with a kept model and its record", out / name)
    # a model that did not train the run's steps: built aside and refused, the shipped agent kept
    from sb3_maxent import MaxEntSAC

    hyperparams = small.hyperparams("sac_per_ere", "Pendulum-v1")
    MaxEntSAC(hyperparams.pop("policy"), "Pendulum-v1", **hyperparams).save(kept)
    refused("trained 0 steps, not its run's 300")
    assert not (folder.parent / ".Pendulum-v1.new").exists()
    kept.unlink()
    refused("is missing")
    for flags in (["--algo", "sac_per_ere"], ["--seed", "0"]):
        with pytest.raises(SystemExit):
            build_main(["--from-run", str(csv_path), *flags])


@pytest.mark.parametrize("algo, env_id", AGENTS)
def test_recorded_command_pastes_into_a_shell(algo, env_id):
    """command.txt is quoted for a shell: split the way a shell splits it, it parses as the train command."""

    command = (pretrained.agent_folder(algo, env_id) / "command.txt").read_text().strip()
    assert command == pretrained.entry(algo, env_id)["command"]
    _check_command(command, algo, env_id)


def _check_command(command, algo, env_id):
    """The command parses as the train command for the agent, or as the benchmark runner's for one run of the zoo
    entry whose model the agent is (``pretrained_build --from-run``)."""
    import shlex

    from benchmarks.run import make_parser as runner_parser
    from benchmarks.suites import SUITES
    from sb3_maxent.cli import make_parser

    argv = shlex.split(command)
    # a shell reads ( ) ; | & < > outside quotes as operators, not as part of a word
    lexer = shlex.shlex(command, posix=True, punctuation_chars=True)
    lexer.whitespace_split = True
    assert list(lexer) == argv, "an unquoted shell operator in the command"
    if argv[:3] == ["python", "-m", "benchmarks.run"]:
        from benchmarks.pretrained_build import RERUN_OUT
        from benchmarks.run import plan
        from benchmarks.suites import RESULTS_DIR

        args = runner_parser().parse_args(argv[3:])
        (job,) = plan(args.suite, args.envs, args.variants, args.seeds, args.steps)  # that one run
        assert SUITES[args.suite].variants[job.variant].zoo_entry[0] == algo and job.env_id == env_id
        assert args.eval_freq is not None and args.eval_episodes is not None
        assert args.out == Path(RERUN_OUT) != RESULTS_DIR  # where the run's own CSV does not mark it done
        return
    assert argv[0] == "sb3-maxent"
    args = make_parser().parse_args(argv[1:])
    assert (args.algo, args.env) == (algo, env_id)
