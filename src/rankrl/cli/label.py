"""``rankrl label``: try a teacher (a VLM and its prompt, the simulated one, or yourself) on rendered frames.

It renders frames from scripted and random episodes of a task (or reuses those of
an earlier run, ``--frames-from DIR``), asks N queries of K frames, and writes::

    DIR/labels.jsonl       one JSON object per query (frames, answer or null + reason,
                           true order, Kendall tau, tokens, latency, ...), page by page
    DIR/sheets/<id>.png    a contact sheet per query: the frames with the teacher's and the true order
    DIR/summary.json       the teacher's counters
    DIR/frames.npz         the frames and their progress, for ``--frames-from``
    DIR/teacher_cache/     the VLM's or the person's response cache (a rerun asks nothing again)

and prints a summary table.  The queries go to the teacher ``--page-size`` at a time
(the labelling page shows each page as one batch), and ``labels.jsonl`` is written as
each page is answered, so an interrupted run keeps every page it finished (and the
cache every answer).  With ``--frames-from`` the queries of the earlier
run's ``labels.jsonl`` are asked again (same kind and K), so a person and a VLM
can be compared on the same frames.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from rankrl.config import (
    IMAGE_DETAILS,
    REASONING_EFFORTS,
    EnvConfig,
    TeacherConfig,
    TrainConfig,
)
from rankrl.envs.episodes import FramePool, collect_frames
from rankrl.errors import ConfigError
from rankrl.methods import QUERY_KINDS, query_kind
from rankrl.teachers import TEACHERS
from rankrl.validation import validate

SAMPLINGS = ("uniform", "spread")


def sample_groups(pool: FramePool, n: int, k: int, rng: np.random.Generator, sampling: str) -> np.ndarray:
    """[n, k] distinct frame indices per query.

    ``uniform``: any k frames (as the training loop samples).  ``spread``: the
    distinct progress levels (rounded to 1e-3) are split into k strata and each
    query takes one frame from a random level of every stratum, so its frames
    differ in progress; with fewer than k levels it falls back to uniform.
    """
    if k > len(pool):
        raise ConfigError("--k", k, f"at most the number of rendered frames ({len(pool)})")
    rounded = np.round(pool.progress, 3)
    levels = np.unique(rounded)
    if sampling == "uniform" or levels.shape[0] < k:
        return np.stack([rng.choice(len(pool), size=k, replace=False) for _ in range(n)])
    strata = np.array_split(levels, k)
    groups = [[int(rng.choice(np.flatnonzero(rounded == rng.choice(stratum)))) for stratum in strata] for _ in range(n)]
    return rng.permuted(np.asarray(groups), axis=1)


def contact_sheet(
    frames: np.ndarray,
    progress: Sequence[float],
    ranking: Optional[Sequence[int]],
    true_order: Sequence[int],
    title: str,
    tile: int = 200,
) -> "Any":
    """A PIL image: the frames in query order, each captioned with its true and teacher rank."""
    from PIL import Image, ImageDraw

    k = len(frames)
    caption_h, title_h, pad = 34, 22, 4
    sheet = Image.new("RGB", (k * (tile + pad) + pad, title_h + tile + caption_h + pad), "white")
    draw = ImageDraw.Draw(sheet)
    draw.text((pad, 4), title, fill="black")
    true_rank = {pos: r + 1 for r, pos in enumerate(true_order)}
    teacher_rank = {pos: r + 1 for r, pos in enumerate(ranking)} if ranking is not None else {}
    for i in range(k):
        x = pad + i * (tile + pad)
        sheet.paste(Image.fromarray(frames[i]).resize((tile, tile)), (x, title_h))
        t = teacher_rank.get(i)
        ok = t is not None and t == true_rank[i]
        line1 = f"#{i}  progress {progress[i]:.3f}"
        line2 = f"true {true_rank[i]}  teacher {t if t is not None else '-'}"
        draw.text((x, title_h + tile + 2), line1, fill="black")
        draw.text((x, title_h + tile + 16), line2, fill="darkgreen" if ok else ("black" if t is None else "red"))
    return sheet


def teacher_config_from_args(args: argparse.Namespace) -> TeacherConfig:
    cfg = TeacherConfig(kind=args.teacher)
    fields = {
        "base_url": args.base_url,
        "model": args.model,
        "api_key_env": args.api_key_env,
        "image_detail": args.detail,
        "reasoning_effort": args.reasoning_effort,
        "temperature": args.temperature,
        "max_output_tokens": args.max_output_tokens,
        "timeout_s": args.timeout,
        "workers": args.workers,
        "requests_per_minute": args.rpm,
        "max_retries": args.max_retries,
        "prompts_file": args.prompts_file,
        "task_description": args.task_description,
        "max_requests": args.max_requests,
        "max_cost": args.max_cost,
        "prices_file": args.prices_file,
        "beta": args.beta,
        "mistake_prob": args.mistake_prob,
        "skip_threshold": args.skip_threshold,
        "equal_threshold": args.equal_threshold,
        "host": args.host,
        "port": args.port,
    }
    if args.reask_skipped:
        cfg.reask_skipped = True
    for name, value in fields.items():
        if value is not None:
            setattr(cfg, name, value)
    if args.label_timeout is not None:
        cfg.label_timeout_s = None if args.label_timeout == 0 else args.label_timeout
    cfg.structured_output = not args.no_structured
    cfg.cache = not args.no_cache
    return cfg


def register_cli(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``label`` subcommand."""
    p = subparsers.add_parser(
        "label",
        help="ask a teacher (VLM, simulated, or you at a web page) to rank rendered frames and audit its answers",
        description="Render frames of a task, ask N queries of K frames, write labels.jsonl, contact sheets "
        "and a summary. Try a VLM and a prompt with this before a training run, or rank the frames yourself "
        "(--teacher human) and compare with a VLM on the same frames (--frames-from).",
    )
    p.add_argument("--task", required=True, help="Meta-World task (short or -v3 name) or cartpole")
    p.add_argument(
        "--teacher", choices=list(TEACHERS), default="sim", help="sim, openai (a VLM), or human (you, at a local web page)"
    )
    p.add_argument(
        "--frames-from",
        type=Path,
        default=None,
        metavar="DIR",
        help="reuse the frames (and queries) of an earlier rankrl label run instead of rendering",
    )
    p.add_argument("--base-url", help="OpenAI-compatible endpoint, e.g. http://localhost:8000/v1")
    p.add_argument("--model", help="model name (default: the TeacherConfig default)")
    p.add_argument("--k", type=int, default=4, help="frames per query (pair and rlvlmf use 2)")
    p.add_argument("--n", type=int, default=8, help="number of queries")
    p.add_argument(
        "--page-size", type=int, default=10, help="queries sent to the teacher at a time (one batch on the labelling page)"
    )
    p.add_argument("--out", type=Path, required=True, help="output directory")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--image-size", type=int, default=300, help="side of the rendered frames (pixels)")
    p.add_argument("--kind", choices=QUERY_KINDS, default="rank", help="rank (PL/BT-Kwise), pair (BT-Pairwise), rlvlmf")
    p.add_argument(
        "--sampling", choices=SAMPLINGS, default="uniform", help="frames per query: uniform or one per progress stratum"
    )
    p.add_argument("--episodes", type=int, default=4, help="episodes to render (first half scripted, rest random)")
    p.add_argument("--stride", type=int, default=5, help="keep every stride-th frame")
    p.add_argument("--max-steps", type=int, default=150, help="steps per episode")
    p.add_argument("--camera", default=None, help="camera (default: the task camera)")
    p.add_argument("--api-key-env", default=None, help="environment variable holding the API key")
    p.add_argument("--detail", choices=IMAGE_DETAILS, default=None)
    p.add_argument("--reasoning-effort", choices=REASONING_EFFORTS, default=None)
    p.add_argument("--temperature", type=float, default=None)
    p.add_argument("--max-output-tokens", type=int, default=None)
    p.add_argument("--timeout", type=float, default=None, help="seconds per request")
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--rpm", type=float, default=None, help="requests per minute")
    p.add_argument("--max-retries", type=int, default=None)
    p.add_argument("--max-requests", type=int, default=None, help="spend cap: requests")
    p.add_argument("--max-cost", type=float, default=None, help="spend cap: estimated USD")
    p.add_argument("--prices-file", default=None)
    p.add_argument("--prompts-file", default=None, help="YAML/JSON prompt overrides")
    p.add_argument("--task-description", default=None)
    p.add_argument("--no-structured", action="store_true", help="ask for free-text answers")
    p.add_argument("--no-cache", action="store_true", help="do not read or write the response cache")
    p.add_argument("--beta", type=float, default=None, help="sim: Plackett-Luce inverse temperature")
    p.add_argument("--mistake-prob", type=float, default=None, help="sim: mistake probability")
    p.add_argument("--skip-threshold", type=float, default=None, help="sim: skip threshold")
    p.add_argument("--equal-threshold", type=float, default=None, help="sim: equal threshold")
    p.add_argument("--host", default=None, help="human: address the labelling page binds to (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=None, help="human: port of the labelling page (default 0: a free one)")
    p.add_argument(
        "--label-timeout",
        type=float,
        default=None,
        help="human: seconds to wait for your labels per page (default 1800; 0: no limit); open queries then abstain",
    )
    p.add_argument("--reask-skipped", action="store_true", help="human: ask again the queries you skipped in an earlier run")
    p.set_defaults(func=func)
    return p


def _validate(args: argparse.Namespace) -> int:
    k = query_kind(args.kind).frames(args.k)
    for name, value, low in (
        ("--k", k, 2),
        ("--n", args.n, 1),
        ("--page-size", args.page_size, 1),
        ("--image-size", args.image_size, 16),
        ("--episodes", args.episodes, 1),
        ("--stride", args.stride, 1),
        ("--max-steps", args.max_steps, 1),
    ):
        if value < low:
            raise ConfigError(name, value, f"an integer >= {low}")
    if args.label_timeout is not None and args.label_timeout < 0:
        raise ConfigError("--label-timeout", args.label_timeout, "seconds >= 0 (0: no limit)")
    return k


FRAMES_FILE = "frames.npz"


def load_frames(frames_from: Path, task: str) -> FramePool:
    """The frames an earlier ``rankrl label`` run saved in ``frames_from``.

    Args:
        frames_from: the earlier run's output directory.
        task: the task of this run (it must be the frames' task).

    Returns:
        The earlier run's frame pool.

    Raises:
        ConfigError: the directory holds no saved frames, or they show another task.
    """
    path = Path(frames_from) / FRAMES_FILE
    try:
        pool, saved_task = FramePool.load(path)
    except (OSError, KeyError, ValueError):
        raise ConfigError(
            "--frames-from", str(frames_from), f"a directory written by rankrl label (it holds {FRAMES_FILE})"
        ) from None
    if saved_task != task:
        raise ConfigError("--task", task, f"{saved_task!r}, the task of the frames in {frames_from}")
    return pool


def earlier_queries(frames_from: Path, kind: str, k: int, n: int, pool_size: int) -> list[tuple[str, list[int]]]:
    """The first queries of an earlier run's ``labels.jsonl``, to ask them again.

    Args:
        frames_from: the earlier run's output directory.
        kind: this run's query kind; the earlier queries are reused only if they all have it.
        k: this run's frames per query; likewise.
        n: at most this many queries are returned.
        pool_size: the number of saved frames (every frame id must be below it).

    Returns:
        (query id, frame ids) per query, in the earlier order; empty when the earlier run
        asked another kind or K, or wrote no ``labels.jsonl``.

    Raises:
        ConfigError: a query names a frame the saved pool does not hold.
    """
    path = Path(frames_from) / "labels.jsonl"
    if not path.is_file():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if not rows or any(r.get("kind") != kind or len(r.get("frame_ids", [])) != k for r in rows):
        return []
    picked = [(str(r["query_id"]), [int(j) for j in r["frame_ids"]]) for r in rows[:n]]
    if any(not 0 <= j < pool_size for _, ids in picked for j in ids):
        raise ConfigError("--frames-from", str(frames_from), f"labels.jsonl whose frame ids match its {FRAMES_FILE}")
    return picked


def query_groups(
    args: argparse.Namespace, pool: FramePool, k: int, rng: np.random.Generator
) -> tuple[list[tuple[str, list[int]]], int]:
    """The queries to ask: the ``--frames-from`` run's (see :func:`earlier_queries`), then new ones.

    Args:
        args: the parsed ``rankrl label`` arguments (``frames_from``, ``kind``, ``n``, ``sampling``).
        pool: the frames.
        k: frames per query.
        rng: draws the new queries.

    Returns:
        (query id, frame ids) per query, and how many of them repeat the earlier run's queries.
    """
    reused = earlier_queries(args.frames_from, args.kind, k, args.n, len(pool)) if args.frames_from else []
    fresh = sample_groups(pool, args.n - len(reused), k, rng, args.sampling) if args.n > len(reused) else []
    taken = {query_id for query_id, _ in reused}
    new_ids = (f"label-{i:04d}" for i in range(10 * args.n) if f"label-{i:04d}" not in taken)
    groups = reused + [(next(new_ids), [int(j) for j in g]) for g in fresh]
    return groups, len(reused)


def func(args: argparse.Namespace) -> int:
    """Run ``rankrl label``; returns the exit code."""
    k = _validate(args)
    env_config = EnvConfig(task=args.task, image_size=args.image_size)
    if args.camera is not None:
        env_config.camera = args.camera
    checked = validate(TrainConfig(preset="custom", env=env_config, teacher=teacher_config_from_args(args)))
    env_config, tcfg = checked.env, checked.teacher
    from rich.console import Console  # torch and the API client load only once the options are valid

    from rankrl.buffer.frames import encode_jpeg
    from rankrl.teachers import Query, make_teacher

    console = Console()
    task = env_config.task  # the full name: validate resolved it
    out: Path = args.out
    t0 = time.perf_counter()
    pool = load_frames(args.frames_from, task) if args.frames_from is not None else None
    (out / "sheets").mkdir(parents=True, exist_ok=True)

    teacher = make_teacher(tcfg, task, args.seed, out)  # first: a missing key fails before any rendering
    try:
        teacher.check_reachable()  # and so does a server that is not there
        if pool is None:
            pool = collect_frames(task, args.seed, env_config, args.episodes, args.stride, args.max_steps)
        render_s = time.perf_counter() - t0
        pool.save(out / FRAMES_FILE, task)
        rng = np.random.default_rng(args.seed)
        groups, reused = query_groups(args, pool, k, rng)
        if args.frames_from is not None:
            console.print(
                f"{len(pool)} frames from {args.frames_from}; {reused} of {len(groups)} queries repeat its labels.jsonl"
            )
        queries = [
            Query(
                query_id=query_id,
                kind=args.kind,
                jpegs=[encode_jpeg(pool.frames[j], quality=tcfg.jpeg_quality) for j in g],
                uids=g,
                progress=[float(pool.progress[j]) for j in g],
                task=task,
            )
            for query_id, g in groups
        ]
        answer_s, results = 0.0, []
        with open(out / "labels.jsonl", "w") as f:
            for start in range(0, len(queries), args.page_size):
                page = queries[start : start + args.page_size]
                t1 = time.perf_counter()
                answered = teacher.answer(page)
                answer_s += time.perf_counter() - t1
                for q, r in zip(page, answered):
                    f.write(json.dumps(label_row(q, r, pool)) + "\n")
                    save_sheet(q, r, pool, out / "sheets")
                f.flush()
                results += answered
        counters = teacher.counters()
        earlier = sum(r.cached for r in results)
        done = f"done: {len(results)} labels written to {out / 'labels.jsonl'}"
        if earlier:
            done += f" ({earlier} of them answered earlier, {len(results) - earlier} now)"
        teacher.finish(done)
    finally:
        teacher.close()

    summary = {
        "task": task,
        "teacher": tcfg.kind,
        "model": tcfg.model if tcfg.kind == "openai" else None,
        "base_url": tcfg.base_url,
        "kind": args.kind,
        "k": k,
        "n": args.n,
        "frames_from": str(args.frames_from) if args.frames_from is not None else None,
        "frames_rendered": len(pool),
        "render_seconds": render_s,
        "answer_seconds": answer_s,
        **counters,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    console.print(summary_table(summary))
    console.print(f"{done}; {len(queries)} contact sheets in {out / 'sheets'}")
    if counters.get("budget_exhausted"):
        console.print("[yellow]the spend cap was reached: later queries were not sent[/yellow]")
    return 0


def label_row(q: "Any", r: "Any", pool: FramePool) -> dict[str, Any]:
    """The ``labels.jsonl`` line of query ``q`` and the teacher's result ``r``."""
    from rankrl.teachers.audit import true_ranking

    audit = r.audit or {}
    return {
        "query_id": q.query_id,
        "kind": q.kind,
        "frame_ids": q.uids,
        "frames": [
            {
                "id": int(j),
                "episode": int(pool.episode[j]),
                "step": int(pool.step[j]),
                "policy": pool.policy[j],
                "progress": float(pool.progress[j]),
            }
            for j in q.uids
        ],
        "teacher_ranking": r.ranking if r.answered else None,
        "tie": r.tie,
        "reason": r.reason,
        "abstained": r.abstained,
        "discarded": r.discarded,
        "true_ranking": true_ranking(q.progress),
        "kendall_tau": audit.get("kendall_tau"),
        "pairwise_accuracy": audit.get("pairwise_accuracy"),
        "top1_accuracy": audit.get("top1_accuracy"),
        "shown_order": r.shown_order,
        "requests": r.requests,
        "input_tokens": r.input_tokens,
        "output_tokens": r.output_tokens,
        "retries": r.retries,
        "cost": r.cost,
        "cached": r.cached,
        "latency_s": r.latency_s,
        "raw": r.raw,
    }


def save_sheet(q: "Any", r: "Any", pool: FramePool, folder: Path) -> None:
    """The contact sheet of query ``q`` and result ``r``, as ``folder/<query id>.png``."""
    from rankrl.teachers.audit import true_ranking

    tau = (r.audit or {}).get("kendall_tau")
    title = f"{q.query_id}  tau={tau:.2f}" if tau is not None else f"{q.query_id}  {r.reason or 'no audit'}"
    sheet = contact_sheet(
        pool.frames[q.uids],
        q.progress,
        r.ranking if r.answered else None,
        true_ranking(q.progress),
        title,
        tile=min(200, pool.frames.shape[2]),
    )
    sheet.save(folder / f"{q.query_id}.png")


def summary_table(summary: dict[str, Any]) -> "Any":
    """A rich table of the label run's counters."""
    from rich.table import Table

    def fmt(v: Any) -> str:
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.4f}"
        return str(v)

    table = Table(title=f"rankrl label: {summary['task']} ({summary['teacher']}, {summary['kind']}, K={summary['k']})")
    table.add_column("counter")
    table.add_column("value", justify="right")
    rows = [
        ("queries", summary["queries"]),
        ("answered", summary["answered_queries"]),
        ("ties", summary["tie_queries"]),
        ("discarded", summary["discarded_queries"]),
        ("abstained", summary["abstained_queries"]),
        ("reasons", ", ".join(f"{k}={v}" for k, v in summary["reasons"].items()) or "-"),
        ("requests", summary["teacher_requests"]),
        ("cached", summary["cached_queries"]),
        ("retries", summary["retries"]),
        ("input tokens", summary["input_tokens"]),
        ("output tokens", summary["output_tokens"]),
        ("estimated cost (USD)", summary["estimated_cost"]),
        ("mean latency (s)", summary["mean_latency_s"]),
        ("Kendall tau", summary["label_kendall_tau"]),
        ("pairwise accuracy", summary["label_pairwise_accuracy"]),
        ("top-1 accuracy", summary["label_top1_accuracy"]),
    ]
    for name, value in rows:
        table.add_row(name, fmt(value))
    return table
