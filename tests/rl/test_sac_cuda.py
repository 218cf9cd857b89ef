"""SAC's CUDA paths: CUDA graphs give the eager numbers, and the update never synchronises with the host.

These run only where a CUDA GPU is present (the CPU paths are covered in test_sac.py).
"""

import numpy as np
import pytest
import torch

from rankrl.buffer.replay import Batch, ReplayBuffer
from rankrl.config import SACConfig
from rankrl.rl.sac import SAC

pytestmark = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")

OBS, ACT, B = 39, 4, 512


def batches(n: int) -> list[Batch]:
    g = torch.Generator().manual_seed(0)
    out = []
    for _ in range(n):
        out.append(
            Batch(
                obs=torch.randn(B, OBS, generator=g).cuda(),
                action=(torch.rand(B, ACT, generator=g) * 2 - 1).cuda(),
                reward=torch.randn(B, generator=g).cuda(),
                next_obs=torch.randn(B, OBS, generator=g).cuda(),
                not_done=torch.ones(B).cuda(),
            )
        )
    return out


def test_cuda_graph_update_matches_eager_and_survives_reset_and_load():
    config = SACConfig(device="cuda")
    eager = SAC(OBS, ACT, config, -np.ones(ACT), np.ones(ACT), seed=0, cuda_graphs=False)
    graphed = SAC(OBS, ACT, config, -np.ones(ACT), np.ones(ACT), seed=0, cuda_graphs=True)
    data = batches(6)
    for i, batch in enumerate(data):
        if i == 3:  # in-place reset and load must keep the captured graph valid
            eager.reset_critic()
            graphed.reset_critic()
            graphed.load_state_dict(eager.state_dict())
        eager.update(batch)
        graphed.update(batch)
    assert graphed.use_cuda_graphs and graphed._graphs, "capture fell back to eager"
    for a, b in zip(eager._learned_tensors(), graphed._learned_tensors()):
        torch.testing.assert_close(a.detach(), b.detach(), rtol=1e-4, atol=1e-5)
    me, mg = eager.metrics(), graphed.metrics()
    assert mg["updates"] == me["updates"] == 6
    assert mg["critic_loss"] == pytest.approx(me["critic_loss"], rel=1e-4)


@pytest.mark.parametrize("cuda_graphs", [False, True])
def test_update_and_sampling_make_no_host_sync(cuda_graphs):
    sac = SAC(OBS, ACT, SACConfig(device="cuda"), -np.ones(ACT), np.ones(ACT), seed=0, cuda_graphs=cuda_graphs)
    buffer = ReplayBuffer(4096, OBS, ACT, device="cuda")
    rng = np.random.default_rng(0)
    for _ in range(2048):
        buffer.add(rng.normal(size=OBS), rng.uniform(-1, 1, ACT), rng.normal(size=OBS), False, 0.0, 1.0)
    generator = torch.Generator(device="cuda").manual_seed(0)
    sac.update(buffer.sample(B, generator, reward="gt"))  # first call: capture (synchronises once)
    torch.cuda.synchronize()
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(4):
            buffer.add(rng.normal(size=OBS), rng.uniform(-1, 1, ACT), rng.normal(size=OBS), False, 0.0, 1.0)
            sac.update(buffer.sample(B, generator, reward="gt"))
    finally:
        torch.cuda.set_sync_debug_mode("default")
    assert sac.metrics()["updates"] == 5
