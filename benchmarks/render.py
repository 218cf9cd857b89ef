"""Render speed: Meta-World's default offscreen rendering vs rankrl's fast settings, 300x300.

Each configuration runs in its own fresh Python process (a GL context per
process, no interference between renderers):

* ``metaworld default``: the env class with ``render_mode="rgb_array"`` and
  ``env.render()`` (Gymnasium's renderer: shadows, reflections, skybox, 4x
  multisampling), visible robot;
* ``rankrl, fast off``: rankrl's renderer with the model's own quality settings, visible robot;
* ``rankrl fast, visible``: fast settings, visible robot;
* ``rankrl fast, transparent``: what the teacher gets (the paper's settings).

Also timed: ``env.step`` + ``render_frame`` with the scripted policy, the
per-step cost of collecting a frame.  The ratio default / rankrl-fast is the
goal (>= 8x on CPU).

    python benchmarks/render.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from typing import Any

TASK = "drawer-open"
SIZE = 300


def _worker(kind: str, frames: int) -> dict[str, float]:
    """Runs in a subprocess: ms per render and per step+render for one configuration."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import numpy as np

    if kind == "metaworld-default":
        import metaworld  # noqa: F401  (registers the envs)
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS
        from metaworld.policies import ENV_POLICY_MAP

        env = ALL_V3_ENVIRONMENTS[f"{TASK}-v3"](render_mode="rgb_array", width=SIZE, height=SIZE)
        env._set_task_called, env._freeze_rand_vec, env.seeded_rand_vec = True, False, True
        env._partially_observable = False
        env.__dict__.pop("sawyer_observation_space", None)
        env.seed(0)
        policy = ENV_POLICY_MAP[f"{TASK}-v3"]()
        render, step = env.render, env.step
        act = lambda obs: np.clip(policy.get_action(obs), -1, 1)  # noqa: E731
    else:
        from rankrl.config import EnvConfig
        from rankrl.envs import make_env

        fast = kind != "rankrl-slow"
        robot = "transparent" if kind == "rankrl-fast-transparent" else "visible"
        env = make_env(TASK, 0, EnvConfig(task=TASK, image_size=SIZE, robot=robot, fast_render=fast))
        render, step, act = env.render_frame, env.step, env.scripted_action
    import warnings

    warnings.simplefilter("ignore")
    obs, _ = env.reset()
    render()  # the first render creates the GL context
    render_s, both_s = [], []
    for _ in range(frames):
        t0 = time.perf_counter()
        obs, *_ = step(act(obs))
        t1 = time.perf_counter()
        frame = render()
        t2 = time.perf_counter()
        render_s.append(t2 - t1)
        both_s.append(t2 - t0)
    assert frame.shape == (SIZE, SIZE, 3)
    env.close()
    return {"render_ms": 1e3 * float(np.median(render_s)), "step_render_ms": 1e3 * float(np.median(both_s))}


KINDS = {
    "metaworld-default": "metaworld default (visible robot)",
    "rankrl-slow": "rankrl, fast settings off (visible)",
    "rankrl-fast-visible": "rankrl fast (visible robot)",
    "rankrl-fast-transparent": "rankrl fast (transparent robot, as the teacher sees)",
}


def _measure(kind: str, frames: int) -> dict[str, float]:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    out = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--worker", kind, "--frames", str(frames)],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(quick: bool = False) -> dict[str, Any]:
    from rich.console import Console
    from rich.table import Table

    frames = 30 if quick else 300
    results = {kind: _measure(kind, frames) for kind in KINDS}
    table = Table(title=f"Render {TASK} at {SIZE}x{SIZE} (median of {frames} frames, ms)")
    table.add_column("configuration")
    table.add_column("render ms/frame", justify="right")
    table.add_column("step + render ms", justify="right")
    for kind, label in KINDS.items():
        table.add_row(label, f"{results[kind]['render_ms']:.1f}", f"{results[kind]['step_render_ms']:.1f}")
    default = results["metaworld-default"]["render_ms"]
    fast = results["rankrl-fast-transparent"]["render_ms"]
    fast_visible = results["rankrl-fast-visible"]["render_ms"]
    Console().print(table)
    Console().print(
        f"speed-up vs Meta-World default: {default / fast:.1f}x as the teacher sees (transparent robot), "
        f"{default / fast_visible:.1f}x with the robot visible (goal >= 8x)"
    )
    return {
        "frames": frames,
        "default_render_ms": default,
        "slow_render_ms": results["rankrl-slow"]["render_ms"],
        "fast_visible_render_ms": fast_visible,
        "fast_render_ms": fast,
        "fast_step_render_ms": results["rankrl-fast-transparent"]["step_render_ms"],
        "default_step_render_ms": results["metaworld-default"]["step_render_ms"],
        "speedup": default / fast,
        "speedup_visible": default / fast_visible,
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="30 frames per configuration instead of 300")
    parser.add_argument("--worker", choices=list(KINDS), help=argparse.SUPPRESS)
    parser.add_argument("--frames", type=int, default=30, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(_worker(args.worker, args.frames)))
    else:
        main(quick=args.quick)
