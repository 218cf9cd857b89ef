"""Typed configuration: one dataclass per part, named presets, validation.

Every module receives its own dataclass (``EnvConfig`` for environments,
``RewardConfig`` for the reward model, ...), never the whole tree.  The whole
tree, ``TrainConfig``, is what a run saves as ``config.json`` and loads back.

Validation (:func:`rankrl.validation.validate`) checks a whole tree once, at the edge
(the CLI, a sweep, :func:`rankrl.loop.train`); the parts trust what they receive.

Presets:

* ``paper``: the hyperparameter table of the paper (appendix "Full
  Hyperparameter List"), field for field.  ``tests/test_config.py`` lists
  that table and checks this preset against it.
* ``quickstart``: a small CPU-friendly variant that still learns in minutes.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

from rankrl.errors import ConfigError
from rankrl.methods import METHODS, method_spec
from rankrl.task_names import resolve_task

ROBOT_VISIBILITY = ("transparent", "fingertips", "ghost", "visible")
INIT_STATES = ("random", "mt1", "fixed")
HAND_INITS = ("metaworld", "rl-vlm-f")
EVAL_STARTS = ("varied", "training")
REWARD_SCALES = ("bound", "none")
UPDATE_SCHEDULES = ("iteration", "step")
LOG_STD_SQUASHES = ("tanh", "clamp")
TIE_MODES = ("weak", "random", "abstain")
REWARD_INPUTS = ("image", "state")
NORMALIZATIONS = ("zscore", "minmax", "none")
VAL_SPLITS = ("resample", "fixed")
DEVICES = ("auto", "cpu", "cuda")
MATMUL_PRECISIONS = ("highest", "high", "medium")
INFERENCE_PRECISIONS = ("float32", "bfloat16")
ROTATIONS = (0, 90, 180, 270)
IMAGE_DETAILS = ("original", "high", "low", "auto")
REASONING_EFFORTS = ("none", "minimal", "low", "medium", "high")


@dataclass
class EnvConfig:
    """Environment and rendering."""

    task: str = "drawer-open"
    """Meta-World task, short (``drawer-open``) or full (``drawer-open-v3``) name, or ``cartpole``."""
    image_size: int = 300
    """Side of the square frames rendered for the teacher (pixels)."""
    camera: str = "task"
    """``task``: rankrl's object-focused free camera; or a Meta-World XML camera (``corner``, ``topview``, ...)."""
    rotation: int = 180
    """Degrees applied to frames of Meta-World's XML cameras, whose up-vector points down (paper: 180).
    Free cameras render upright and are not rotated."""
    robot: str = "transparent"
    """Robot arm and gripper: ``transparent``, ``fingertips`` (only the gripper's white and cyan
    fingers drawn), ``ghost`` (partly visible) or ``visible``."""
    max_episode_steps: int = 500
    """Steps after which an episode is truncated (paper: 500)."""
    init_states: str = "random"
    """Where each episode's object starts (Meta-World):
    ``random``: a fresh object position from the task's range at every reset (BPref, PEBBLE);
    ``mt1``: one of Meta-World's 50 positions, pre-drawn with the run's seed (its MT1 benchmark);
    ``fixed``: one object position per task (RL-VLM-F's edited task files, see
    docs/environments.md), overridable with ``start_position``.
    Where evaluation episodes start is ``eval.starts``.  CartPole has only ``random``."""
    hand_init: str = "metaworld"
    """Where the hand starts (Meta-World), whatever ``init_states`` is: ``metaworld`` (Meta-World's
    own start) or ``rl-vlm-f`` (RL-VLM-F's edited task files, which move it next to the object for
    drawer-open, button-press and door-open; Meta-World's for every other task).  ``hand_start``
    overrides both."""
    start_position: Optional[tuple[float, ...]] = None
    """``fixed`` only: Meta-World's reset vector (the object position, for some tasks followed by
    the goal), overriding the task's fixed start."""
    hand_start: Optional[tuple[float, float, float]] = None
    """The hand's start (x, y, z), overriding ``hand_init``."""
    fast_render: bool = True
    """No shadows, reflections, skybox or multisampling (about 8x faster on CPU)."""


@dataclass
class RewardConfig:
    """Reward model and its training."""

    input: str = "image"
    """``image`` (the paper's CNN on frames) or ``state`` (an MLP on the state vector)."""
    image_size: int = 300
    """Side of the square frames the CNN sees (paper: 300)."""
    ensemble_size: int = 3
    """Reward networks in the ensemble (paper: 3)."""
    lr: float = 3e-4
    """Adam learning rate of the reward networks (paper: 3e-4)."""
    batch_size: int = 40
    """Queries per reward-training batch (paper: 40)."""
    epochs: int = 25
    """Most epochs per reward fit (paper: 25)."""
    patience: int = 5
    """Epochs without a better validation loss before a fit stops early (paper: 5)."""
    val_fraction: float = 0.2
    """Share of the queries held out to validate each fit (paper: 0.20)."""
    reward_clip: float = 5.0
    """Learned rewards are clipped to [-reward_clip, reward_clip] after normalisation."""
    logit_scale: float = 1.0
    """Factor on the bounded (tanh) scores inside the PL / BT likelihood: ``exp(logit_scale * r)``.
    1 is the paper's formula.  With one frame per item a score lies in (-1, 1), so a consistent
    teacher pushes every winning frame to the bound, where tanh's gradient vanishes and frames of
    different progress get one reward; a larger scale lets the likelihood be met inside tanh's
    linear range.  It does not change what SAC sees (members are normalised).  See docs/reward.md."""
    warm_start: bool = True
    """Each fit continues from the members' previous parameters (PEBBLE); False re-creates them
    and fits every label from scratch.  See docs/reward.md."""
    val_split: str = "resample"
    """Which queries validate each fit (early stopping): ``resample`` draws a new split at every
    fit; ``fixed`` keeps every query on the side it was first drawn for, so a warm-started member
    is never validated on a query it trained on in an earlier fit.  See docs/reward.md."""
    inference_batch_size: int = 512
    """Frames per batch when relabelling the buffer and scoring queries (paper: 512)."""
    inference_precision: str = "float32"
    """Relabelling and query scoring: ``float32``, or ``bfloat16`` for the network's trunk (its
    convolutions, or the MLP's hidden layers) under autocast, the head in float32.  Training
    stays float32.  bfloat16 moves rewards by a few percent of their spread; see docs/reward.md."""
    normalization: str = "zscore"
    """How learned rewards are normalised before SAC: ``zscore``, ``minmax`` or ``none``."""
    mlp_hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden layers of the state-based MLP reward."""
    device: str = "auto"
    """Where the reward model runs: ``auto`` (CUDA when available), ``cpu`` or ``cuda``."""


@dataclass
class TeacherConfig:
    """Who ranks the frames: the simulated teacher, a VLM over an OpenAI-compatible API, or a person."""

    kind: str = "sim"
    """``sim`` (ground-truth progress, no network), ``openai`` (any OpenAI-compatible endpoint) or
    ``human`` (a person at a local web page)."""
    # --- simulated teacher noise models (composable) ---
    beta: Optional[float] = None
    """Stochastic teacher: sample rankings from Plackett-Luce with inverse temperature beta over progress. None: rational."""
    mistake_prob: float = 0.0
    """With this probability return a corrupted ranking."""
    skip_threshold: Optional[float] = None
    """Abstain when no frame's progress exceeds this value."""
    equal_threshold: Optional[float] = None
    """Progress differences under this value count as equal (tie for pairs, abstain for lists)."""
    ties: str = "weak"
    """What the simulated teacher answers for frames of equal progress (identical-looking frames):
    ``weak``: a weak order, the tied frames in one tier (PL over tied sets, no BT pairs among them;
    a pair becomes a tie, label 0.5; a query whose frames all tie abstains); ``random``: a strict
    ranking with ties broken at random; ``abstain``: abstain whenever two frames tie.  See
    docs/teachers.md."""
    prompt_cues: bool = True
    """Follow the task prompt's rule for frames of equal progress where it names one (Button Press:
    prefer the fingertips closer to the button), as the VLM is told to."""
    # --- VLM teacher ---
    model: str = "gpt-5.6-luna"
    base_url: Optional[str] = None
    api_key_env: str = "OPENAI_API_KEY"
    """Name of the environment variable that holds the API key (the key itself is never stored)."""
    image_detail: str = "original"
    """Detail level sent with each image: ``original``, ``high``, ``low`` or ``auto`` (paper: original)."""
    reasoning_effort: Optional[str] = None
    """Sent only when set (the paper uses ``none``: no reasoning parameter is sent)."""
    temperature: Optional[float] = None
    """Sampling temperature sent to the VLM; None sends none (the endpoint's default)."""
    max_output_tokens: Optional[int] = None
    """Output-token limit sent with each request; None sends none."""
    timeout_s: float = 180.0
    """Seconds one VLM request may take before it is retried (paper: 180)."""
    workers: int = 5
    """Queries sent to the VLM concurrently (paper: 5)."""
    requests_per_minute: float = 80.0
    """Rate limit on VLM requests (paper: 80 per minute)."""
    max_retries: int = 5
    """Retries of a failed request (with backoff) before the query is discarded."""
    structured_output: bool = True
    """Ask for the ranking through a JSON schema; a server that rejects it is then asked in free text."""
    jpeg_quality: int = 95
    """JPEG quality of the frames ``rankrl label`` encodes for the teacher (training runs use ``loop.jpeg_quality``)."""
    prompts_file: Optional[str] = None
    """YAML or JSON file overriding the goal prompt, task descriptions and RL-VLM-F prompts."""
    task_description: Optional[str] = None
    """Replaces the prompt's description of the run's task (default: the paper's task prompt)."""
    max_requests: Optional[int] = None
    """Spend cap: stop querying after this many requests."""
    max_cost: Optional[float] = None
    """Spend cap: stop querying after this estimated cost (USD)."""
    prices_file: Optional[str] = None
    """JSON price table {model: {"input": usd_per_M, "output": usd_per_M}} overriding the built-in one."""
    cache: bool = True
    """Persistent response cache: a resumed or repeated run never pays twice for one query."""
    cache_dir: Optional[str] = None
    """Where the cache lives; default: inside the run directory."""
    max_unanswered_iterations: int = 3
    """Stop training (resumable) after this many feedback iterations in a row in which the teacher answered no query; 0: never."""
    # --- human teacher ---
    host: str = "127.0.0.1"
    """Address the labelling page binds to: loopback by default; ``0.0.0.0`` exposes it to the network."""
    port: int = 0
    """Port of the labelling page; 0 picks a free one (the URL is printed when the server starts)."""
    latency_s: float = 0.0
    """Simulated teacher only: seconds each batch of answers takes, standing in for a VLM's
    latency (benchmarks and tests of ``loop.async_feedback``)."""
    label_timeout_s: Optional[float] = 1800.0
    """Seconds the loop waits for the person's labels per feedback iteration; the queries still open
    then abstain (reason ``timeout``) and training goes on.  None waits as long as it takes."""
    reask_skipped: bool = False
    """Ask again the queries the person skipped in an earlier run (a "can't tell" stays answered)."""


@dataclass
class SACConfig:
    """Soft Actor-Critic."""

    hidden: tuple[int, ...] = (256, 256, 256)
    """Hidden layer widths of the actor and of each critic (paper: 3 x 256)."""
    batch_size: int = 512
    """Transitions per SAC update (paper: 512)."""
    updates_per_step: float = 1.0
    """SAC updates per environment step (paper: 1.0)."""
    actor_lr: float = 3e-4
    """Adam learning rate of the policy (paper: 3e-4)."""
    critic_lr: float = 3e-4
    """Adam learning rate of the critics (paper: 3e-4)."""
    alpha_lr: float = 1e-4
    """Adam learning rate of the entropy temperature alpha (paper: 1e-4)."""
    init_alpha: float = 0.1
    """Initial entropy temperature alpha (paper: 0.1)."""
    target_entropy: Optional[float] = None
    """None: -|A|."""
    log_std_bounds: tuple[float, float] = (-5.0, 2.0)
    """The policy's log standard deviation (before tanh) stays within these bounds."""
    log_std_squash: str = "tanh"
    """How the actor's raw output becomes a log std within ``log_std_bounds``.  ``tanh``: mapped
    smoothly onto the interval (PEBBLE's and CleanRL's actor; at initialisation the std is about
    exp(-1.5) = 0.22).  ``clamp``: used as it is and clamped (Stable-Baselines3's, with bounds
    (-20, 2); at initialisation the std is about 1, so early actions are far wider)."""
    huber: bool = True
    """Huber critic loss (paper); False: squared error."""
    target_q_clip: float = 200.0
    """TD targets are clipped to [-target_q_clip, target_q_clip] (paper: 200)."""
    grad_clip: float = 10.0
    """Gradient norm clip of the actor and the critics (paper: 10)."""
    max_critic_loss: float = 1000.0
    """Updates whose critic loss exceeds this are skipped."""
    target_update_every: int = 2
    """Updates between soft updates of the target critics (paper: 2)."""
    tau: float = 0.005
    """Soft target-update rate: Qtarg <- (1 - tau) Qtarg + tau Q."""
    gamma: float = 0.99
    """Discount factor."""
    device: str = "auto"
    """Where SAC and the replay buffer live: ``auto`` (CUDA when available), ``cpu`` or ``cuda``."""
    log_every: int = 100
    """Not read: SAC's metrics are gathered once per iteration (kept so saved config.json files load)."""
    compile: bool = False
    """torch.compile the update (no faster on CPU, see benchmarks/sac.py; offered for CUDA)."""
    matmul_precision: str = "highest"
    """float32 matmuls in SAC, as in ``torch.set_float32_matmul_precision``: ``highest`` is exact
    float32; ``high`` allows TF32 on CUDA; ``medium`` also allows bfloat16 products with float32
    accumulation (CUDA, and CPUs with AMX or AVX512-BF16, about 1.5x faster updates).  Weights,
    optimiser state and losses stay float32.  See docs/sac.md."""


@dataclass
class LoopConfig:
    """Algorithms 1-4: warm-up, feedback iterations, relabel, SAC."""

    method: str = "pl"
    """Feedback method: ``pl``, ``bt-kwise``, ``bt-pairwise``, ``rl-vlm-f`` or ``oracle`` (see rankrl.methods)."""
    k: int = 4
    """Frames per ranking query (PL, BT-Kwise). Pairwise methods use 2."""
    m: int = 4
    """Queries per feedback iteration."""
    total_steps: int = 100_000
    """Environment steps of the whole run (paper: 100,000)."""
    steps_per_iteration: int = 500
    """Environment steps per iteration, one trajectory (paper: 500, so 200 iterations)."""
    warmup_iterations: int = 18
    """Iterations of Algorithm 1's state-entropy warm-up before feedback starts (paper: 18)."""
    buffer_capacity: int = 100_000
    """Transitions (and frames) the replay buffer holds (paper: 100,000)."""
    jpeg_quality: int = 95
    """JPEG quality of the frames stored in the buffer (paper: 95)."""
    sampling: str = "uniform"
    """Which frames a query shows: ``uniform`` (paper), ``state-diverse``, ``disagreement`` or ``entropy`` (docs/choices.md)."""
    candidate_pool: int = 1024
    """Frames the non-uniform samplings choose their queries from (paper: 1024)."""
    entropy_k: int = 5
    """Neighbour k of the warm-up's k-nearest-neighbour state entropy (PEBBLE: 5)."""
    critic_reset: bool = True
    """Re-create the critics when warm-up ends, keeping the actor (paper: enabled)."""
    reward_scale: str = "bound"
    """How rewards are scaled before SAC sees them.  ``bound``: each reward is divided by its bound
    (Meta-World's dense reward by 10, CartPole's by 1, the learned reward by
    ``reward.reward_clip``), so |r| <= 1 and every discounted return lies within
    1/(1 - gamma) = 100, inside ``sac.target_q_clip``; the clip then guards against divergence
    and never flattens values.  ``none``: rewards as they are.  See docs/learning.md."""
    random_steps: int = 0
    """Uniform random actions for the first steps (0 in the paper: warm-up uses SAC's own policy)."""
    update_schedule: str = "iteration"
    """When SAC learns.  ``iteration``: the paper's Algorithms 1 and 4, one trajectory with the
    policy fixed, then its ``steps_per_iteration * sac.updates_per_step`` updates.  ``step``:
    ``sac.updates_per_step`` updates after every environment step, as Stable-Baselines3 and most
    SAC code do (``train_freq = 1``), so the policy changes within an episode.  The Oracle only:
    a learned reward is relabelled once per iteration, so new transitions have none before then."""
    async_feedback: bool = False
    """Answer each feedback iteration's queries in the background while SAC trains, and add their
    labels to the next iteration's reward fit (instead of waiting for the teacher before the
    fit).  For slow teachers (a VLM: 5-20 s per query).  See docs/choices.md, "Asynchronous feedback"."""
    seed: int = 0
    """Seed of the environments, the networks and every sampler (paper: 0-4)."""


@dataclass
class EvalConfig:
    """Evaluation: deterministic episodes of the current policy."""

    every_iterations: int = 20
    """Iterations between evaluations, and one after the last (paper: 20, i.e. 10,000 steps)."""
    episodes: int = 20
    """Deterministic-policy episodes per evaluation (paper: 20)."""
    starts: str = "varied"
    """Where the evaluation episodes start.  ``varied``: episode i of every evaluation starts from
    the i-th of ``episodes`` object positions drawn from the task's Meta-World range with the
    run's seed, so the starts are distinct, the same at every evaluation and for every method at
    that seed; the hand starts as in training.  ``training``: from the training start mode; with
    ``env.init_states = fixed`` every episode then starts from the one fixed start, and a
    deterministic policy repeats one trajectory (a rate of 0 or 100 %)."""


@dataclass
class LogConfig:
    """Where and how a run is recorded."""

    out: Optional[str] = None
    """Run directory; default ``runs/<task>-<configuration key>-s<seed>`` (rankrl.run_names.run_name)."""
    checkpoint_every: int = 20
    """Iterations between checkpoints (paper: 20); the last iteration is checkpointed too."""
    video_every: int = 20
    """Iterations between evaluation videos (paper: 20); 0 records none."""
    video_stride: int = 5
    """Every n-th frame of an evaluation episode goes into its video (paper: 5)."""
    tensorboard: bool = True
    """Write TensorBoard event files under ``tb/`` in the run directory."""
    wandb: bool = False
    """Also log to Weights & Biases (needs the ``wandb`` extra)."""
    wandb_project: str = "rankrl"
    """Weights & Biases project the run is logged to."""
    progress_bar: bool = True
    """Show the live progress bar (plain lines when not on a terminal)."""


@dataclass
class TrainConfig:
    """Everything a training run needs; saved as ``config.json`` in the run directory."""

    preset: str = "paper"
    """The preset the config started from (``paper`` or ``quickstart``), or ``custom``."""
    env: EnvConfig = field(default_factory=EnvConfig)
    """Environment and rendering."""
    teacher: TeacherConfig = field(default_factory=TeacherConfig)
    """Who ranks the frames."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Reward model and its training."""
    sac: SACConfig = field(default_factory=SACConfig)
    """Soft Actor-Critic."""
    loop: LoopConfig = field(default_factory=LoopConfig)
    """Algorithms 1-4: warm-up, feedback iterations, relabelling, SAC."""
    eval: EvalConfig = field(default_factory=EvalConfig)
    """Evaluation of the deterministic policy."""
    log: LogConfig = field(default_factory=LogConfig)
    """Run directory, checkpoints, videos and loggers."""

    @property
    def iterations(self) -> int:
        return self.loop.total_steps // self.loop.steps_per_iteration

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2, sort_keys=False) + "\n")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TrainConfig":
        return _from_dict(cls, _upgrade(data), "")

    @classmethod
    def load(cls, path: str | Path) -> "TrainConfig":
        return cls.from_dict(json.loads(Path(path).read_text()))


def _upgrade(data: dict[str, Any]) -> dict[str, Any]:
    """A ``config.json`` written before a field existed, in today's terms, meaning what it meant then.

    Before ``env.hand_init``, ``init_states = fixed`` also moved the hand to RL-VLM-F's start.
    Before ``eval.starts``, evaluation started from the training start mode.
    """
    data = copy.deepcopy(data)
    env, evaluation = data.get("env"), data.get("eval")
    if _saved_without(env, "hand_init", _ENV_FIELDS_BEFORE_HAND_INIT):
        env["hand_init"] = "rl-vlm-f" if env["init_states"] == "fixed" else "metaworld"
    if _saved_without(evaluation, "starts", ("every_iterations", "episodes")):
        evaluation["starts"] = "training"
    return data


_ENV_FIELDS_BEFORE_HAND_INIT = (
    "task", "image_size", "camera", "rotation", "robot", "max_episode_steps", "init_states", "start_position",
    "hand_start", "fast_render",
)


def _saved_without(section: Any, new_field: str, saved_fields: tuple[str, ...]) -> bool:
    """Whether ``section`` was saved before ``new_field`` existed: it holds every field a saved
    section held then (``saved_fields``), and not ``new_field``.  A hand-written partial section
    is not upgraded: its missing fields take today's defaults."""
    return isinstance(section, dict) and new_field not in section and set(saved_fields) <= set(section)


def _from_dict(cls: type, data: dict[str, Any], prefix: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in data.items():
        if key not in fields:
            raise ConfigError(f"{prefix}{key}", value, f"one of the fields {sorted(fields)}")
        sub = _SECTIONS.get(key) if cls is TrainConfig else None
        if sub is not None:
            kwargs[key] = _from_dict(sub, value, f"{key}.")
        elif isinstance(value, list):
            kwargs[key] = tuple(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


_SECTIONS: dict[str, type] = {
    "env": EnvConfig,
    "teacher": TeacherConfig,
    "reward": RewardConfig,
    "sac": SACConfig,
    "loop": LoopConfig,
    "eval": EvalConfig,
    "log": LogConfig,
}


# --------------------------------------------------------------------------- presets


def paper_preset() -> TrainConfig:
    """The paper's hyperparameter table (see the module docstring), plus what the paper leaves out.

    The paper does not say where episodes start.  Its per-seed success rates are graded
    (multiples of 5 %), so its 20 evaluation episodes started from different object
    positions.  The preset draws a fresh object position from Meta-World's range at every
    reset (``env.init_states = "random"``, BPref's and RL-VLM-F's convention), starts the hand
    where RL-VLM-F's task files put it, next to the object (``env.hand_init = "rl-vlm-f"``),
    and evaluates from 20 distinct starts (``eval.starts = "varied"``).  Its robot is
    transparent, but its Button Press prompt ranks by the "white-and-cyan fingertips", so its
    frames showed them: ``env.robot = "fingertips"``.  See docs/learning.md, section 9.
    """
    return TrainConfig(
        preset="paper",
        env=EnvConfig(init_states="random", hand_init="rl-vlm-f", robot="fingertips"),
        eval=EvalConfig(starts="varied"),
    )


def quickstart_preset() -> TrainConfig:
    """Small and CPU-friendly: PL (K=4, M=8) on Drawer Open from varied starts, a 64x64 image reward, SAC at 2x128, 30,000 steps.

    The drawer starts anywhere in Meta-World's range (``env.init_states = random``) and the
    hand next to its handle, as in RL-VLM-F's task file (``env.hand_init = rl-vlm-f``), so the
    warm-up's exploration already moves the drawer and the teacher's labels carry signal from
    the first feedback iteration.  The likelihood's logit scale is 10, as in the published PL
    runs (docs/reward.md).  SAC's networks are 2x128, for the 10-minute budget on 2 cores (at
    2x256 the run learnt as well and took 13 minutes); M is 8, not the paper's 4: at M = 4
    (with 64x64 frames) seed 1 ended at 40 % on one thread.  Why these and not Door Close,
    and the runs behind them: docs/learning.md, section 10.
    """
    return TrainConfig(
        preset="quickstart",
        env=EnvConfig(task="drawer-open", image_size=96, init_states="random", hand_init="rl-vlm-f"),
        teacher=TeacherConfig(kind="sim"),
        reward=RewardConfig(image_size=64, ensemble_size=3, epochs=25, inference_batch_size=1024, logit_scale=10.0),
        sac=SACConfig(hidden=(128, 128), batch_size=256, updates_per_step=1.0),
        loop=LoopConfig(
            method="pl",
            k=4,
            m=8,
            total_steps=30_000,
            steps_per_iteration=500,
            warmup_iterations=4,
            buffer_capacity=30_000,
        ),
        eval=EvalConfig(every_iterations=10, episodes=10),
        log=LogConfig(checkpoint_every=10, video_every=20),
    )


PRESETS = {"paper": paper_preset, "quickstart": quickstart_preset}


def get_preset(name: str) -> TrainConfig:
    if name not in PRESETS:
        raise ConfigError("preset", name, f"one of {sorted(PRESETS)}")
    return PRESETS[name]()


# --------------------------------------------------------------------------- validation


def _choice(name: str, value: Any, choices: tuple) -> None:
    if value not in choices:
        raise ConfigError(name, value, f"one of {list(choices)}")


def _at_least(name: str, value: Any, lower: float, *, integer: bool = True) -> None:
    kind = int if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or value < lower:
        raise ConfigError(name, value, f"{'an integer' if integer else 'a number'} >= {lower}")


def _fraction(name: str, value: Any, *, open_right: bool = True) -> None:
    ok = isinstance(value, (int, float)) and 0 <= value and (value < 1 if open_right else value <= 1)
    if not ok:
        raise ConfigError(name, value, f"a number in [0, 1{')' if open_right else ']'}")


def check_env(e: EnvConfig) -> None:
    """Check an environment's fields, normalising ``e`` in place (the task's full name, tuples of
    floats); raise :class:`ConfigError` naming the first bad one.  :func:`check_fields` calls it;
    tools that build an env without a whole run's config (``rankrl preview``) call it alone."""
    e.task = resolve_task(e.task)
    _at_least("env.image_size", e.image_size, 16)
    _choice("env.rotation", e.rotation, ROTATIONS)
    _choice("env.robot", e.robot, ROBOT_VISIBILITY)
    _at_least("env.max_episode_steps", e.max_episode_steps, 1)
    _choice("env.init_states", e.init_states, INIT_STATES)
    if e.task == "cartpole" and e.init_states != "random":
        raise ConfigError("env.init_states", e.init_states, "'random' for cartpole (mt1 and fixed are Meta-World modes)")
    _choice("env.hand_init", e.hand_init, HAND_INITS)
    for name, length in (("start_position", None), ("hand_start", 3)):
        value = getattr(e, name)
        if value is None:
            continue
        if name == "start_position" and e.init_states != "fixed":
            raise ConfigError(f"env.{name}", value, "None unless env.init_states is 'fixed'")
        if e.task == "cartpole":
            raise ConfigError(f"env.{name}", value, "None for cartpole (a Meta-World setting)")
        ok = isinstance(value, (tuple, list)) and len(value) > 0 and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        )
        if not ok or (length is not None and len(value) != length):
            raise ConfigError(f"env.{name}", value, f"a list of {length or 'one or more'} numbers")
        setattr(e, name, tuple(float(v) for v in value))
    if not isinstance(e.camera, str) or not e.camera:
        raise ConfigError("env.camera", e.camera, "'task' or a Meta-World camera name")


def check_fields(cfg: TrainConfig) -> None:
    """Check every field this module can judge alone, normalising ``cfg`` in place (the task's full
    name, tuples of floats); raise :class:`ConfigError` naming the first bad one.

    Call :func:`rankrl.validation.validate` instead: it works on a copy and also checks the
    fields whose choices are registries of a higher layer (``teacher.kind``, ``loop.sampling``).
    """
    _choice("preset", cfg.preset, tuple(PRESETS) + ("custom",))
    check_env(cfg.env)

    t = cfg.teacher
    if t.beta is not None:
        _at_least("teacher.beta", t.beta, 0, integer=False)
    _fraction("teacher.mistake_prob", t.mistake_prob, open_right=False)
    _at_least("teacher.latency_s", t.latency_s, 0, integer=False)
    _choice("teacher.ties", t.ties, TIE_MODES)
    for name in ("skip_threshold", "equal_threshold"):
        value = getattr(t, name)
        if value is not None:
            _at_least(f"teacher.{name}", value, 0, integer=False)
    _choice("teacher.image_detail", t.image_detail, IMAGE_DETAILS)
    if t.reasoning_effort is not None:
        _choice("teacher.reasoning_effort", t.reasoning_effort, REASONING_EFFORTS)
    _at_least("teacher.timeout_s", t.timeout_s, 0.001, integer=False)
    _at_least("teacher.workers", t.workers, 1)
    _at_least("teacher.requests_per_minute", t.requests_per_minute, 0.001, integer=False)
    _at_least("teacher.max_retries", t.max_retries, 0)
    _at_least("teacher.jpeg_quality", t.jpeg_quality, 1)
    if t.max_requests is not None:
        _at_least("teacher.max_requests", t.max_requests, 0)
    if t.max_cost is not None:
        _at_least("teacher.max_cost", t.max_cost, 0, integer=False)
    _at_least("teacher.max_unanswered_iterations", t.max_unanswered_iterations, 0)
    if not isinstance(t.host, str) or not t.host.strip() or any(c.isspace() or c in "/?#@" for c in t.host):
        raise ConfigError("teacher.host", t.host, "an IP address or host name to bind, e.g. 127.0.0.1")
    if isinstance(t.port, bool) or not isinstance(t.port, int) or not 0 <= t.port <= 65535:
        raise ConfigError("teacher.port", t.port, "an integer in [0, 65535] (0 picks a free port)")
    timeout = t.label_timeout_s
    if timeout is not None and (isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or timeout <= 0):
        raise ConfigError("teacher.label_timeout_s", timeout, "None (no limit) or a number of seconds > 0")
    if not isinstance(t.reask_skipped, bool):
        raise ConfigError("teacher.reask_skipped", t.reask_skipped, "true or false")

    r = cfg.reward
    _choice("reward.input", r.input, REWARD_INPUTS)
    if r.input == "image":
        # The paper CNN's four strided convolutions need at least 47 pixels a side.
        _at_least("reward.image_size", r.image_size, 47)
    _at_least("reward.ensemble_size", r.ensemble_size, 1)
    _at_least("reward.lr", r.lr, 1e-12, integer=False)
    _at_least("reward.batch_size", r.batch_size, 1)
    _at_least("reward.epochs", r.epochs, 1)
    _at_least("reward.patience", r.patience, 1)
    _fraction("reward.val_fraction", r.val_fraction)
    _at_least("reward.reward_clip", r.reward_clip, 1e-6, integer=False)
    _at_least("reward.logit_scale", r.logit_scale, 1e-6, integer=False)
    _at_least("reward.inference_batch_size", r.inference_batch_size, 1)
    _choice("reward.normalization", r.normalization, NORMALIZATIONS)
    _choice("reward.val_split", r.val_split, VAL_SPLITS)
    _choice("reward.inference_precision", r.inference_precision, INFERENCE_PRECISIONS)
    _choice("reward.device", r.device, DEVICES)

    s = cfg.sac
    _at_least("sac.batch_size", s.batch_size, 1)
    _at_least("sac.updates_per_step", s.updates_per_step, 0, integer=False)
    for name in ("actor_lr", "critic_lr", "alpha_lr", "init_alpha", "tau"):
        _at_least(f"sac.{name}", getattr(s, name), 1e-12, integer=False)
    _fraction("sac.gamma", s.gamma)
    _at_least("sac.target_update_every", s.target_update_every, 1)
    _at_least("sac.log_every", s.log_every, 1)
    _choice("sac.device", s.device, DEVICES)
    _choice("sac.matmul_precision", s.matmul_precision, MATMUL_PRECISIONS)
    _choice("sac.log_std_squash", s.log_std_squash, LOG_STD_SQUASHES)
    bounds = s.log_std_bounds
    numbers = isinstance(bounds, (list, tuple)) and len(bounds) == 2 and all(
        isinstance(b, (int, float)) and not isinstance(b, bool) for b in bounds)
    if not (numbers and bounds[0] < bounds[1]):
        raise ConfigError("sac.log_std_bounds", bounds, "two numbers [low, high] with low < high, e.g. [-5, 2]")
    if not s.hidden or any((not isinstance(h, int)) or h < 1 for h in s.hidden):
        raise ConfigError("sac.hidden", s.hidden, "a non-empty list of positive layer widths")

    lp = cfg.loop
    _choice("loop.method", lp.method, METHODS)
    _at_least("loop.k", lp.k, 2)
    _at_least("loop.m", lp.m, 1)
    _at_least("loop.total_steps", lp.total_steps, 0)
    _at_least("loop.steps_per_iteration", lp.steps_per_iteration, 1)
    if lp.total_steps < lp.steps_per_iteration:
        raise ConfigError("loop.total_steps", lp.total_steps,
                          f"at least loop.steps_per_iteration ({lp.steps_per_iteration}): a run is whole iterations")
    _at_least("loop.warmup_iterations", lp.warmup_iterations, 0)
    _at_least("loop.buffer_capacity", lp.buffer_capacity, 1)
    _at_least("loop.jpeg_quality", lp.jpeg_quality, 1)
    if lp.jpeg_quality > 100:
        raise ConfigError("loop.jpeg_quality", lp.jpeg_quality, "an integer in [1, 100]")
    _at_least("loop.candidate_pool", lp.candidate_pool, 2)
    _at_least("loop.entropy_k", lp.entropy_k, 1)
    _choice("loop.reward_scale", lp.reward_scale, REWARD_SCALES)
    _at_least("loop.random_steps", lp.random_steps, 0)
    _choice("loop.update_schedule", lp.update_schedule, UPDATE_SCHEDULES)
    if lp.update_schedule == "step" and method_spec(lp.method).learns_reward:
        raise ConfigError(
            "loop.update_schedule", lp.update_schedule,
            f"'iteration' for loop.method {lp.method!r}: 'step' is for the Oracle, whose reward is known "
            "when a transition is collected (a learned reward is relabelled once per iteration)",
        )
    _at_least("loop.seed", lp.seed, 0)
    if lp.k > lp.candidate_pool:
        raise ConfigError("loop.k", lp.k, f"at most loop.candidate_pool ({lp.candidate_pool})")

    _at_least("eval.every_iterations", cfg.eval.every_iterations, 1)
    _at_least("eval.episodes", cfg.eval.episodes, 1)
    _choice("eval.starts", cfg.eval.starts, EVAL_STARTS)
    _at_least("log.checkpoint_every", cfg.log.checkpoint_every, 1)
    _at_least("log.video_every", cfg.log.video_every, 0)
    _at_least("log.video_stride", cfg.log.video_stride, 1)


def replace(cfg: TrainConfig, **sections: dict[str, Any]) -> TrainConfig:
    """A copy of ``cfg`` with fields replaced per section: ``replace(cfg, loop={"k": 3})``."""
    new = copy.deepcopy(cfg)
    for section, values in sections.items():
        if section not in _SECTIONS:
            raise ConfigError(section, values, f"one of the sections {sorted(_SECTIONS)}")
        target = getattr(new, section)
        names = {f.name for f in dataclasses.fields(target)}
        for key, value in values.items():
            if key not in names:
                raise ConfigError(f"{section}.{key}", value, f"one of the fields {sorted(names)}")
            setattr(target, key, value)
    return new


def apply_overrides(cfg: TrainConfig, overrides: dict[str, Any]) -> TrainConfig:
    """Apply dotted overrides (``{"loop.k": 3, "env.task": "door-close"}``), as sweeps declare them."""
    sections: dict[str, dict[str, Any]] = {}
    new = copy.deepcopy(cfg)
    for dotted, value in overrides.items():
        if dotted == "preset":
            continue
        if "." not in dotted:
            raise ConfigError(dotted, value, "a dotted field name such as 'loop.k' or 'env.task'")
        section, key = dotted.split(".", 1)
        sections.setdefault(section, {})[key] = tuple(value) if isinstance(value, list) else value
    return replace(new, **sections)
