"""enjoy, record-video and plot for every zoo key: train a few hundred steps, then run, record, plot."""

import subprocess
import sys

import cv2
import pytest

from sb3_maxent.cli import main

CASES = [
    ("sacd", "CartPole-v1", []),
    ("maxent_sac", "Pendulum-v1", ["normalize:True"]),  # VecNormalize statistics saved and reloaded
    ("sac_ere", "Pendulum-v1", []),
    ("soft_dqn", "CartPole-v1", []),
]


@pytest.mark.parametrize("algo, env_id, extra", CASES)
def test_train_enjoy_record_video(algo, env_id, extra, tmp_path, capsys):
    logs = str(tmp_path)
    train = ["train", "--algo", algo, "--env", env_id, "-n", "300", "-f", logs, "--eval-episodes", "1"]
    assert main([*train, "--hyperparams", "learning_starts:50", *extra]) == 0
    assert main(["enjoy", "--algo", algo, "--env", env_id, "-f", logs, "--no-render", "-n", "250"]) == 0
    out = capsys.readouterr().out
    assert "episodes in 250 steps" in out and "Mean return" in out
    assert main(["record-video", "--algo", algo, "--env", env_id, "-f", logs, "-n", "60"]) == 0
    (video,) = (tmp_path / algo / f"{env_id}_1" / "videos").glob("*.mp4")
    capture = cv2.VideoCapture(str(video))  # playable: a decoder reads its frames back
    frames = 0
    while capture.read()[0]:
        frames += 1
    capture.release()
    assert frames >= 60
    assert main(["plot", "--algo", algo, "--env", env_id, "-f", logs, "-o", str(tmp_path / "plot.png")]) == 0
    assert (tmp_path / "plot.png").stat().st_size > 1000


@pytest.mark.parametrize(
    "command, message",
    [
        (["enjoy", "--algo", "sacd", "--env", "CartPole-v1", "--no-render"], "no run of sacd on CartPole-v1"),
        (["record-video", "--algo", "nope", "--env", "CartPole-v1"], "unknown --algo"),
        (["plot", "--algo", "sacd", "--env", "CartPole-v1"], "no monitor files"),
    ],
)
def test_missing_agents_exit_2(command, message, tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "sb3_maxent.cli", *command, "-f", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert message in result.stderr and "Traceback" not in result.stderr
