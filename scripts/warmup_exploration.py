"""What the warm-up's state-entropy reward finds novel, and whether warm-up moves the object.

PEBBLE's warm-up rewards a state by its distance to its k-th nearest neighbour
among the buffer's states, over the whole observation.  In Meta-World that
vector holds the hand and gripper (which the policy moves), the object (which it
moves only by touching it), the previous frame, and the goal (which it never
moves).  This script takes a buffer of warm-up states, finds each state's k-th
neighbour as the warm-up does (:func:`rankrl.rl.entropy.knn_neighbour`), and
splits the squared distance between the two over those groups of dimensions.
It also counts the warm-up episodes in which the task's progress moved at all.

Two sources of states:

* a run directory: the first ``loop.warmup_iterations`` iterations of the replay
  buffer in its latest checkpoint (read-only), i.e. the states the warm-up policy
  actually reached;
* ``--simulate TASK``: uniform random actions from the given initial-state mode
  (the policy at the very start of warm-up), so that modes can be compared
  without a run.

    python scripts/warmup_exploration.py runs/reproduce/button-press/pl-k4-m4/seed0
    python scripts/warmup_exploration.py --simulate drawer-open --init-states fixed random mt1
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch

from rankrl.checkpoint import latest_checkpoint, load_checkpoint
from rankrl.config import HAND_INITS, TrainConfig, apply_overrides, check_env, get_preset
from rankrl.envs import make_env
from rankrl.errors import ConfigError
from rankrl.rl.entropy import knn_neighbour

METAWORLD_GROUPS = {
    "hand": slice(0, 3),
    "gripper": slice(3, 4),
    "object": slice(4, 7),
    "object quat": slice(7, 11),
    "2nd object": slice(11, 18),
    "previous frame": slice(18, 36),
    "goal": slice(36, 39),
}
MOVED = 0.02
"""Progress above this at any step of an episode counts as the object having moved."""


def groups_for(obs_dim: int) -> dict[str, slice]:
    """Meta-World's named groups for its 39-float observation, else one group per dimension."""
    if obs_dim == 39:
        return METAWORLD_GROUPS
    return {f"dim {i}": slice(i, i + 1) for i in range(obs_dim)}


def novelty_shares(states: np.ndarray, k: int) -> dict[str, float]:
    """Each group's share of the squared distance from every state to its k-th neighbour (the shares sum to 1)."""
    x = torch.as_tensor(states, dtype=torch.float64)
    _, rows = knn_neighbour(x, x, k)
    diff2 = (x - x[rows]).pow(2).numpy()
    total = diff2.sum()
    if total == 0:
        raise SystemExit("every warm-up state is the same: nothing is novel")
    return {name: float(diff2[:, cut].sum() / total) for name, cut in groups_for(states.shape[1]).items()}


def episode_progress(progress: np.ndarray, steps: int) -> np.ndarray:
    """The highest progress of each ``steps``-long episode."""
    usable = len(progress) // steps * steps
    return progress[:usable].reshape(-1, steps).max(axis=1)


def from_run(run_dir: Path) -> tuple[str, np.ndarray, np.ndarray, int]:
    cfg = TrainConfig.load(run_dir / "config.json")
    ckpt = latest_checkpoint(run_dir)
    if ckpt is None:
        raise SystemExit(f"{run_dir}: no complete checkpoint")
    columns = load_checkpoint(ckpt)["buffer"]["columns"]
    steps = cfg.loop.steps_per_iteration
    n = cfg.loop.warmup_iterations * steps
    if len(columns["next_obs"]) < n:
        raise SystemExit(f"{run_dir}: the checkpoint holds {len(columns['next_obs'])} states, warm-up has {n}")
    label = f"{run_dir} ({cfg.env.task}, {cfg.env.init_states} starts, the run's warm-up policy)"
    best = episode_progress(columns["progress"][:n].numpy(), steps)
    return label, columns["next_obs"][:n].numpy(), best, cfg.loop.entropy_k


def simulated(
    task: str, mode: str, episodes: int, seed: int, hand: str | None = None
) -> tuple[str, np.ndarray, np.ndarray, int]:
    """Random-action episodes of ``task`` from ``mode`` starts, the hand per ``hand`` (default: the paper preset's)."""
    overrides = {"env.task": task, "env.init_states": mode}
    if hand is not None:
        overrides["env.hand_init"] = hand
    cfg = apply_overrides(get_preset("paper"), overrides)
    check_env(cfg.env)
    env = make_env(cfg.env.task, seed, cfg.env)
    rng = np.random.default_rng(seed)
    states, best = [], []
    try:
        for episode in range(episodes):
            env.reset(seed=seed * 100_000 + episode)
            highest = 0.0
            for _ in range(cfg.env.max_episode_steps):
                action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
                obs, _, terminated, truncated, info = env.step(action)
                states.append(obs)
                highest = max(highest, float(info["progress"]))
                if terminated or truncated:
                    break
            best.append(highest)
    finally:
        env.close()
    label = f"{task}, {mode} starts, {cfg.env.hand_init} hand, uniform random actions, {episodes} episodes"
    return label, np.asarray(states), np.asarray(best), cfg.loop.entropy_k


def report(label: str, states: np.ndarray, best: np.ndarray, k: int) -> None:
    """Print where novelty lies in ``states`` and how many episodes (``best``: each one's highest progress) moved the object."""
    shares = novelty_shares(states, k)
    print(f"\n{label}: {len(states):,} states, k = {k}")
    print("  share of the squared distance to the k-th neighbour:")
    for name, share in shares.items():
        print(f"    {name:<15} {share:6.1%}")
    print(f"  episodes that moved the object (progress > {MOVED}): {int((best > MOVED).sum())} of {len(best)}; "
          f"highest progress {best.max():.2f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="*", help="run directories with a checkpoint past warm-up")
    p.add_argument("--simulate", metavar="TASK", help="collect random-action episodes of TASK instead")
    p.add_argument("--init-states", nargs="+", default=["fixed"], help="initial-state modes for --simulate")
    p.add_argument("--episodes", type=int, default=18, help="episodes per mode for --simulate (the paper's warm-up: 18)")
    p.add_argument("--hand-init", choices=HAND_INITS, default=None,
                   help="where the hand starts for --simulate (default: the paper preset's)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if not args.runs and not args.simulate:
        p.error("give run directories or --simulate TASK")
    try:
        for run in args.runs:
            report(*from_run(run))
        for mode in args.init_states if args.simulate else []:
            report(*simulated(args.simulate, mode, args.episodes, args.seed, args.hand_init))
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
