import pytest
import torch as th

# Two torch threads on two shared cores can run many times slower than one.
th.set_num_threads(1)


@pytest.fixture(autouse=True)
def _single_thread():
    th.set_num_threads(1)
