"""sb3_maxent.common.observations: the two layouts of repeated observation batches."""

import pytest
import torch as th

from sb3_maxent.common.observations import repeat_observations


def test_blocks_and_interleaved_layouts():
    batch = th.tensor([[1.0], [2.0]])
    assert repeat_observations(batch, 3, "blocks").flatten().tolist() == [1, 2, 1, 2, 1, 2]
    assert repeat_observations(batch, 3, "interleaved").flatten().tolist() == [1, 1, 1, 2, 2, 2]
    # (M*B, ...) blocks reshape to (M, B, ...); (B*K, ...) interleaved to (B, K, ...)
    assert th.equal(repeat_observations(batch, 3).reshape(3, 2)[:, 1], th.full((3,), 2.0))
    assert th.equal(repeat_observations(batch, 3, "interleaved").reshape(2, 3)[1], th.full((3,), 2.0))
    nested = repeat_observations({"a": batch, "b": batch * 10}, 2, "interleaved")
    assert nested["b"].flatten().tolist() == [10, 10, 20, 20]
    assert repeat_observations(batch, 1) is batch
    with pytest.raises(ValueError, match="layout"):
        repeat_observations(batch, 2, "rows")
