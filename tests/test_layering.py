"""The core stands apart from the zoo: the classes import and train with the zoo's libraries absent."""

import subprocess
import sys

BLOCKER = """
import importlib.abc, sys
BLOCKED = ("rl_zoo3", "optuna", "sqlalchemy", "matplotlib", "moviepy", "pybullet", "pybullet_envs_gymnasium",
           "Box2D", "yaml")
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)")
        return None
sys.meta_path.insert(0, Blocker())
"""

TRAIN_EACH = """
import os, tempfile
import torch as th
th.set_num_threads(1)
import sb3_maxent
from sb3_maxent import DSPG, SACD, SQL, MaxEntSAC, SoftDQN, EREReplayBuffer
OUT = tempfile.mkdtemp()  # a folder of its own, so that parallel test workers never share a file
small = dict(buffer_size=200, learning_starts=20, batch_size=8, policy_kwargs=dict(net_arch=[8]))
for cls, env in ((SACD, "CartPole-v1"), (SoftDQN, "CartPole-v1"), (MaxEntSAC, "Pendulum-v1"), (DSPG, "Pendulum-v1"),
                 (SQL, "Pendulum-v1")):
    model = cls("MlpPolicy", env, **small)
    model.learn(40)
    model.save(os.path.join(OUT, "model.zip"))
    cls.load(os.path.join(OUT, "model.zip"))
MaxEntSAC("MlpPolicy", "Pendulum-v1", replay_buffer_class=EREReplayBuffer, **small).learn(30)
import sb3_maxent.pretrained
model = sb3_maxent.pretrained.load("sacd", "CartPole-v1")
print("ok", sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED))
"""


def test_the_classes_import_and_train_without_the_zoo():
    result = subprocess.run([sys.executable, "-c", BLOCKER + TRAIN_EACH], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    assert result.stdout.strip().endswith("ok []")


def test_the_zoo_says_what_to_install_when_it_is_missing():
    result = subprocess.run(
        [sys.executable, "-c", BLOCKER + "import sb3_maxent.zoo"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode != 0 and "pip install 'sb3_maxent[zoo]'" in result.stderr


def test_import_sb3_maxent_does_not_load_the_zoo():
    code = "import sys, sb3_maxent; print(sorted(m for m in ('rl_zoo3', 'optuna', 'sqlalchemy') if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == "[]", result.stderr[-2000:]
