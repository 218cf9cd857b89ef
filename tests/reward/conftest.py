"""Reward tests run torch with one intra-op thread.

Their batches (64x64 frames, small MLPs) gain nothing from more threads, and on
a shared 2-core machine two spinning OpenMP threads made one evidence fit 7x
slower (52 s against 7 s).
"""

import pytest
import torch


@pytest.fixture(autouse=True)
def _one_torch_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
