"""What makes :class:`rankrl.rl.sac.SAC` fast and exactly resumable, kept apart from the algorithm.

* **Precision and threads**: :func:`matmul_precision` sets torch's float32
  matmul precision around SAC's own work only; :func:`one_cpu_thread` runs a
  small ``act`` on one CPU thread.
* **The skip flag**: :func:`make_adam` builds fused Adam optimisers that skip
  their step while a flag on the device holds 1, so an update whose critic
  loss is too large is dropped without a host sync.
* **CUDA graphs**: :func:`capture_update` records one update (and the target
  update) so that later updates replay it.
* **Exact resume**: :func:`optimizer_tensors`, :func:`load_optimizer_in_place`
  (in place, so captured graphs stay valid) and :func:`to_cpu`.
"""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any, NamedTuple

import torch
from torch import Tensor

# ----------------------------------------------------------------------------- precision and threads


SMALL_ACT_BATCH = 64
"""``act`` on at most this many observations runs on one CPU thread."""


@contextlib.contextmanager
def one_cpu_thread(enabled: bool) -> Iterator[None]:
    """Run torch on one thread inside the block.

    A single observation's matmuls are tiny, but MKL still splits them across
    threads; on a CPU shared with the simulator the thread handshakes cost
    ten times the arithmetic (about 70 us against 900 us per ``act`` on a busy
    2-core machine).
    """
    if not enabled:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


@contextlib.contextmanager
def matmul_precision(precision: str) -> Iterator[None]:
    """``torch.set_float32_matmul_precision(precision)`` inside the block; torch's settings are restored after.

    The setting is global in torch, so SAC sets it around its own work only:
    the reward model and the user's code keep theirs.
    """
    backends = torch.backends
    saved = (torch.get_float32_matmul_precision(), backends.mkldnn.matmul.fp32_precision, backends.cuda.matmul.fp32_precision)
    torch.set_float32_matmul_precision(precision)
    try:
        yield
    finally:
        torch.set_float32_matmul_precision(saved[0])
        backends.mkldnn.matmul.fp32_precision, backends.cuda.matmul.fp32_precision = saved[1:]


# ----------------------------------------------------------------------------- the skip flag: gated fused Adam


def make_adam(params: Sequence[Tensor], lr: float, skip: Tensor) -> torch.optim.Adam:
    """Fused Adam whose steps are skipped while the 0-dim float tensor ``skip`` holds 1.

    This reuses the ``found_inf`` protocol of torch's fused optimisers (what
    ``torch.amp.GradScaler`` uses to skip steps with overflowing gradients): a
    skipped step leaves parameters, moments and the step count unchanged, and
    the flag is read on the device, not on the host.  Optimiser state is
    created up front (by one skipped step) so that every tensor an update
    writes exists before a CUDA graph is captured.

    Args:
        params: the parameters to optimise.
        lr: the learning rate.
        skip: the 0-dim float flag: 1 skips the step.
    """
    params = list(params)
    opt = torch.optim.Adam(params, lr=lr, fused=True, capturable=params[0].device.type == "cuda")
    opt.found_inf = skip  # read by Adam.step when fused
    saved = skip.clone()
    with torch.no_grad():
        skip.fill_(1.0)
        for p in params:
            p.grad = torch.zeros_like(p)
        opt.step()
        skip.copy_(saved)
    opt.zero_grad(set_to_none=True)
    return opt


def optimizer_tensors(opt: torch.optim.Optimizer) -> list[Tensor]:
    """Every state tensor of an optimiser (moments and step counts), in parameter order."""
    return [t for group in opt.param_groups for p in group["params"] for t in opt.state[p].values()]


@torch.no_grad()
def load_optimizer_in_place(opt: torch.optim.Optimizer, state: dict[str, Any]) -> None:
    """``opt.load_state_dict(state)``, but copying into the existing state tensors (captured graphs stay valid)."""
    old = {p: dict(opt.state[p]) for group in opt.param_groups for p in group["params"]}
    opt.load_state_dict(state)
    for p, tensors in old.items():
        for key, tensor in tensors.items():
            tensor.copy_(opt.state[p][key])
            opt.state[p][key] = tensor


# ----------------------------------------------------------------------------- CUDA graphs


class CapturedUpdate(NamedTuple):
    """One captured update: copy a batch into ``inputs``, replay ``step``, and ``target`` when due."""

    inputs: dict[str, Tensor]
    step: torch.cuda.CUDAGraph
    target: torch.cuda.CUDAGraph


def capture_update(
    step: Callable[..., None],
    target_update: Callable[[], None],
    inputs: dict[str, Tensor],
    mutable: Sequence[Tensor],
) -> CapturedUpdate | None:
    """Capture ``step(**inputs)`` and ``target_update()`` as CUDA graphs on the device of ``inputs``.

    The warm-up runs before capture really update, so every tensor in ``mutable``
    (all that an update writes) is snapshotted first and put back afterwards.

    Args:
        step: one update from the tensors named in ``inputs``, pure device work.
        target_update: the target-network update.
        inputs: the static input tensors the graphs read; later updates copy their batch into them.
        mutable: every tensor ``step`` and ``target_update`` write to.

    Returns:
        The captured graphs, or None (with a warning) if capture failed: the caller then runs eagerly.
    """
    device = next(iter(inputs.values())).device
    with torch.no_grad():
        snapshot = [t.detach().clone() for t in mutable]
    try:
        side = torch.cuda.Stream(device=device)
        side.wait_stream(torch.cuda.current_stream(device))
        with torch.cuda.stream(side):
            for _ in range(3):
                step(**inputs)
                target_update()
        torch.cuda.current_stream(device).wait_stream(side)
        step_graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(step_graph):
            step(**inputs)
        target_graph = torch.cuda.CUDAGraph()
        with torch.cuda.graph(target_graph, pool=step_graph.pool()):
            target_update()
    except Exception as exc:  # noqa: BLE001 - any capture failure falls back to the eager path
        warnings.warn(f"SAC: CUDA graph capture failed ({exc!r}); using the eager update", stacklevel=4)
        captured = None
    else:
        captured = CapturedUpdate(inputs, step_graph, target_graph)
    with torch.no_grad():
        for t, saved in zip(mutable, snapshot):
            t.copy_(saved)
    return captured


# ----------------------------------------------------------------------------- checkpoints


def to_cpu(tree: Any) -> Any:
    """A copy of a nested dict/list of tensors with every tensor on the CPU."""
    if isinstance(tree, Tensor):
        return tree.detach().cpu().clone()
    if isinstance(tree, dict):
        return {k: to_cpu(v) for k, v in tree.items()}
    if isinstance(tree, (list, tuple)):
        return type(tree)(to_cpu(v) for v in tree)
    return tree
