"""The hub layout of a shipped agent (``sb3-maxent package``), as rl_zoo3's ``push_to_hub`` uploads it."""

from __future__ import annotations

import shutil
from pathlib import Path

from sb3_maxent import pretrained


def package(source: Path, algo: str, env_id: str, out: Path) -> Path:
    """Copy an agent folder into the hub layout rl_zoo3's ``push_to_hub`` uploads: ``<algo>-<env>.zip``,
    ``config.yml``, ``env_kwargs.yml``, ``vec_normalize.pkl`` (if any), ``results.json``, ``README.md``."""
    out.mkdir(parents=True, exist_ok=True)
    info = pretrained.entry(algo, env_id)
    shutil.copy(source / info["model"], out / f"{algo}-{env_id}.zip")
    for name in ("config.yml", "results.json", "README.md"):
        if (source / name).is_file():
            shutil.copy(source / name, out / name)
    if (source / "vecnormalize.pkl").is_file():
        shutil.copy(source / "vecnormalize.pkl", out / "vec_normalize.pkl")
    (out / "env_kwargs.yml").write_text("{}\n")
    return out
