"""Reward model: inference throughput and training time per update, batched vs a naive per-frame loop.

Sizes: the paper's reward input (300x300, inference batch 512) and the
quickstart's (64x64, batch 1024); a 3-member ensemble of the paper CNN.

* **inference**: frames/s of ``RewardModel.predict`` on decoded uint8 frames,
  with members run one after another (``loop``) and together (``vmap``),
  against a naive loop that scores one frame at a time, member by member.
* **training step**: one Adam step of all three members on a batch of 40
  rankings of K = 4 (160 frames), batched PL loss, against a naive step that
  scores each frame alone and sums each query's PL terms in Python (quick
  mode times the naive step on 4 of the 40 rankings and scales by 10).
* **update**: a whole ``RewardModel.fit`` (25 epochs, early stopping off) on
  a dataset of the size a run holds mid-way: 400 rankings at 300x300 (paper:
  100 iterations x M = 4), 240 at 64x64 (quickstart: 30 iterations x M = 8).
  Where the table says "extrapolated", fewer epochs were run and the time
  scaled to 25 (every epoch costs the same: fixed data, no early stop).

Frames are random pixels: the CNN's cost does not depend on content.

    python benchmarks/reward.py [--quick]
"""

from __future__ import annotations

import argparse
import io
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from rankrl.config import RewardConfig
from rankrl.reward import PreferenceDataset, RewardModel
from rankrl.reward.nets import images_to_tensor

K = 4
EPOCHS = 25
SIZES = {"paper": (300, 512, 400), "quickstart": (64, 1024, 240)}  # image size, inference batch, rankings


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


def _seconds(fn: Callable[[], Any], device: torch.device, repeats: int, warmup: bool = True) -> float:
    """Mean wall time of ``fn`` (after one warm-up call unless ``warmup=False``)."""
    if warmup:
        fn()
        _sync(device)
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    _sync(device)
    return (time.perf_counter() - start) / repeats


def _naive_scores(model: RewardModel, frames: np.ndarray) -> list[float]:
    """One frame at a time, one member at a time, one host sync per score."""
    out = []
    with torch.inference_mode():
        for frame in frames:
            x = images_to_tensor(frame[None], model.config.image_size, model.device)
            out.append(sum(float(m(x)) for m in model.members) / len(model.members))
    return out


def _batched_step(model: RewardModel, optimizers: list, frames: torch.Tensor, ranking: torch.Tensor) -> None:
    from rankrl.reward.losses import plackett_luce_nll

    x = images_to_tensor(frames, model.config.image_size, model.device)
    for member, opt in zip(model.members, optimizers):
        loss = plackett_luce_nll(member(x).view(-1, K), ranking)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()


def _naive_step(model: RewardModel, optimizers: list, frames: torch.Tensor, ranking: torch.Tensor) -> None:
    """Per-query, per-frame forward and a Python loop over rank positions (as pairwise-era codebases do)."""
    size = model.config.image_size
    for member, opt in zip(model.members, optimizers):
        total = 0.0
        for q in range(ranking.shape[0]):
            scores = [member(images_to_tensor(frames[q * K + i][None], size, model.device))[0] for i in range(K)]
            ordered = [scores[int(i)] for i in ranking[q]]
            for k in range(K - 1):
                total = total - ordered[k] + torch.logsumexp(torch.stack(ordered[k:]), 0)
        loss = total / ranking.shape[0]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()


def _dataset(n_rankings: int, size: int, rng: np.random.Generator) -> PreferenceDataset:
    from PIL import Image

    n_frames = n_rankings * K
    ds = PreferenceDataset()
    pool = []
    for _ in range(64):  # distinct JPEGs, reused: decoding is done once per uid anyway
        buf = io.BytesIO()
        Image.fromarray(rng.integers(0, 256, (size, size, 3), dtype=np.uint8)).save(buf, format="JPEG", quality=95)
        pool.append(buf.getvalue())
    for q in range(n_rankings):
        uids = list(range(q * K, q * K + K))
        ds.add_ranking(uids, rng.permutation(K).tolist(), "bench", q // 4, [pool[u % len(pool)] for u in uids])
    assert ds.num_frames == n_frames
    return ds


def bench_size(name: str, quick: bool, device: str) -> dict[str, Any]:
    size, batch, rankings = SIZES[name]
    rng = np.random.default_rng(0)
    cfg = RewardConfig(image_size=size, inference_batch_size=batch, device=device, patience=EPOCHS + 1)
    model = RewardModel(cfg, seed=0, evaluation="loop")
    dev = model.device
    cpu = dev.type == "cpu"
    result: dict[str, Any] = {"size": size, "device": dev.type}

    # --- inference
    n_infer = (128 if size == 300 else 2048) if quick else (1024 if size == 300 else 8192)
    if not cpu:
        n_infer *= 4
    frames = rng.integers(0, 256, (n_infer, size, size, 3), dtype=np.uint8)
    for evaluation in ("loop", "vmap"):
        model.evaluation = evaluation
        t = _seconds(lambda: model.predict(frames), dev, repeats=1 if quick else 2)
        result[f"infer_{evaluation}_fps"] = n_infer / t
    model.evaluation = "loop"
    n_naive = (4 if size == 300 else 64) if quick else (32 if size == 300 else 256)
    t = _seconds(lambda: _naive_scores(model, frames[:n_naive]), dev, repeats=1, warmup=False)
    result["infer_naive_fps"] = n_naive / t

    # --- one training step: 40 rankings of K frames, all members
    optimizers = [torch.optim.Adam(m.parameters(), lr=cfg.lr) for m in model.members]
    step_frames = torch.as_tensor(rng.integers(0, 256, (cfg.batch_size * K, size, size, 3), dtype=np.uint8)).to(dev)
    ranking = torch.stack([torch.randperm(K) for _ in range(cfg.batch_size)]).to(dev)
    result["step_batched_s"] = _seconds(lambda: _batched_step(model, optimizers, step_frames, ranking), dev, 1 if quick else 5)
    # the naive step's cost is linear in the queries: quick mode times 4 of the 40 and scales by 10
    q = 4 if quick else cfg.batch_size
    t = _seconds(lambda: _naive_step(model, optimizers, step_frames[: q * K], ranking[:q]), dev, 1, warmup=False)
    result["step_naive_s"] = t * cfg.batch_size / q

    # --- one update: a whole fit
    if quick:
        rankings = 50 if size == 300 else rankings // 4
    if quick:
        epochs_run = 1 if size == 300 else 5
    else:
        epochs_run = 1 if (cpu and size == 300) else EPOCHS
    ds = _dataset(rankings, size, rng)
    fit_model = RewardModel(RewardConfig(**{**cfg.__dict__, "epochs": epochs_run}), seed=0)
    fit_model.cache.update(ds)  # decoding is a one-off per frame (cached across updates), not part of an update
    start = time.perf_counter()
    metrics = fit_model.fit(ds, "pl")
    _sync(dev)
    elapsed = time.perf_counter() - start
    assert metrics["epochs"] == epochs_run
    result.update(
        rankings=rankings,
        update_epochs_run=epochs_run,
        update_s=elapsed * EPOCHS / epochs_run,
        update_extrapolated=epochs_run != EPOCHS,
    )
    return result


def main(quick: bool = False, device: str = "auto") -> dict[str, Any]:
    from rich.console import Console
    from rich.table import Table

    results = {name: bench_size(name, quick, device) for name in SIZES}
    dev = results["paper"]["device"]
    table = Table(title=f"Reward model, 3-member CNN ensemble ({dev}, {torch.get_num_threads()} threads)")
    table.add_column("measure")
    for name, r in results.items():
        table.add_column(f"{name} {r['size']}x{r['size']}", justify="right")
    rows = [
        ("inference, members in turn (frames/s)", lambda r: f"{r['infer_loop_fps']:,.0f}"),
        ("inference, members vmapped (frames/s)", lambda r: f"{r['infer_vmap_fps']:,.0f}"),
        ("inference, naive per frame (frames/s)", lambda r: f"{r['infer_naive_fps']:,.1f}"),
        ("  speed-up batched / naive", lambda r: f"{max(r['infer_loop_fps'], r['infer_vmap_fps']) / r['infer_naive_fps']:,.0f}x"),
        ("train step, 40 rankings x 3 members (s)", lambda r: f"{r['step_batched_s']:.3f}"),
        ("train step, naive per query (s)", lambda r: f"{r['step_naive_s']:.3f}"),
        ("  speed-up batched / naive", lambda r: f"{r['step_naive_s'] / r['step_batched_s']:,.1f}x"),
        ("update: fit, 25 epochs (s)", lambda r: f"{r['update_s']:,.1f}" + (" *" if r["update_extrapolated"] else "")),
        ("  rankings in the dataset", lambda r: f"{r['rankings']}"),
    ]
    for label, fmt in rows:
        table.add_row(label, *(fmt(r) for r in results.values()))
    console = Console()
    console.print(table)
    if any(r["update_extrapolated"] for r in results.values()):
        ran = ", ".join(f"{n}: {r['update_epochs_run']}" for n, r in results.items() if r["update_extrapolated"])
        console.print(f"* extrapolated to 25 epochs from epochs actually run ({ran})")
    for name, r in results.items():
        best = max(r["infer_loop_fps"], r["infer_vmap_fps"])
        console.print(
            f"{name}: batched inference / naive per-frame loop = {best / r['infer_naive_fps']:,.0f}x; "
            f"batched train step / naive = {r['step_naive_s'] / r['step_batched_s']:,.1f}x"
        )
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer frames and epochs (extrapolated)")
    parser.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"])
    args = parser.parse_args()
    main(quick=args.quick, device=args.device)
