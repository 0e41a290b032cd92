"""The built docs render their equations offline (MathJax bundled), checked in headless Chromium.

The README's test command builds the docs into ``docs/_build/html`` before pytest runs; ``.ci/run`` installs
Debian's Chromium first.
"""

import shutil
import subprocess
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "_build" / "html" / "modules" / "sacd.html"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None or not PAGE.is_file(), reason="needs Chromium and the built docs")
def test_equations_render_offline(tmp_path):
    html = PAGE.read_text()
    assert "_static/mathjax/" in html and "cdn.jsdelivr" not in html  # MathJax from the build, not the web
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"]
    flags += ["--disable-background-networking", "--disable-component-update", "--disable-sync"]
    flags += [f"--user-data-dir={tmp_path}", "--virtual-time-budget=15000", "--allow-file-access-from-files"]
    result = subprocess.run(
        [CHROMIUM, *flags, "--dump-dom", PAGE.as_uri()], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.count("<mjx-container") >= 10  # the page's equations, typeset
    assert "\\(" not in result.stdout  # no raw LaTeX left
