"""rankrl.reward.trainer: the input cache's layout does not change what a batch holds."""

import numpy as np
import torch

from rankrl.reward.trainer import InputCache


class _States:
    """The two calls InputCache makes of a dataset; each frame's state is its uid, repeated."""

    def __init__(self, uids):
        self._uids = np.asarray(uids, np.int64)

    def uids(self) -> np.ndarray:
        return self._uids

    def inputs(self, uids: np.ndarray) -> np.ndarray:
        return np.repeat(np.asarray(uids, np.float32)[:, None], 3, axis=1)


def _cache(*updates) -> InputCache:
    cache = InputCache("state", torch.device("cpu"), obs_dim=3)
    for uids in updates:
        cache.update(_States(uids))
    return cache


def test_a_cache_grown_in_steps_and_one_rebuilt_at_once_give_the_same_batch_in_uid_order():
    grown = _cache([50, 10, 90], [50, 10, 90, 30, 70])  # as a run adds labels, fit after fit
    rebuilt = _cache([10, 30, 50, 70, 90])  # as a resumed run restores them in one pass
    wanted = np.array([90, 30, 10])
    rows_grown = torch.as_tensor(grown.rows(wanted))
    rows_rebuilt = torch.as_tensor(rebuilt.rows(wanted))
    assert not torch.equal(rows_grown, rows_rebuilt)  # the layouts differ...
    batch_grown = grown.data[grown.in_uid_order(rows_grown)]
    batch_rebuilt = rebuilt.data[rebuilt.in_uid_order(rows_rebuilt)]
    assert torch.equal(batch_grown, batch_rebuilt)  # ...the batch does not
    assert batch_grown[:, 0].tolist() == [10.0, 30.0, 90.0]


def test_uid_order_of_every_row_is_the_uids_sorted():
    cache = _cache([7, 3], [7, 3, 11, 1], [5])
    everything = torch.arange(len(cache))
    assert cache.data[cache.in_uid_order(everything)][:, 0].tolist() == [1.0, 3.0, 5.0, 7.0, 11.0]
