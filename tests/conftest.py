import os
import subprocess
import sys

import pytest
import torch as th

# Two torch threads on two shared cores can run many times slower than one.
th.set_num_threads(1)


@pytest.fixture(autouse=True)
def _single_thread():
    th.set_num_threads(1)


@pytest.fixture
def run_into_a_gone_reader():
    """Runs ``python -m <args>`` with its stdout a pipe whose reader is already gone, as when ``| head -1`` has
    closed: the command's first output fails, every time (a reader that closes later would race its writes)."""

    def run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
        read_end, write_end = os.pipe()
        os.close(read_end)
        try:
            return subprocess.run(
                [sys.executable, "-m", *args], stdout=write_end, stderr=subprocess.PIPE, timeout=timeout
            )
        finally:
            os.close(write_end)

    return run


@pytest.fixture
def bf16_anywhere(monkeypatch):
    """``precision="bf16"`` under bfloat16 autocast on any CPU. Where a CPU has neither AMX nor AVX-512 BF16 the
    package keeps float32 (bf16 is slower there), which would leave a bf16 test testing float32; torch emulates
    bf16 there, slowly, with the same dtypes and rounding."""
    from sb3_maxent.common import precision

    monkeypatch.setattr(precision, "bf16_is_fast", lambda device: True)


@pytest.fixture
def postgres_url():
    """The PostgreSQL server CI starts (.ci/postgres.sh); skipped without one, failed where CI requires it."""
    url = os.environ.get("SB3_MAXENT_TEST_POSTGRES_URL")
    if not url:
        if os.environ.get("SB3_MAXENT_REQUIRE_POSTGRES") == "1":
            pytest.fail("SB3_MAXENT_TEST_POSTGRES_URL is not set but SB3_MAXENT_REQUIRE_POSTGRES=1")
        pytest.skip("no PostgreSQL server: set SB3_MAXENT_TEST_POSTGRES_URL (see .ci/postgres.sh)")
    return url
