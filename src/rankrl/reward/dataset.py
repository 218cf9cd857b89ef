"""The preference dataset: every label the teacher gave, with its own copy of each frame.

A label is either

* a **ranking**: K frame uids (in the order they were shown) and ``order``, the
  positions into those uids from best to worst, with ``tiers``, the tier of
  each rank position (``0, 1, ..., K-1`` for a strict ranking; equal values
  for frames the teacher called equal, see :mod:`rankrl.reward.losses`); or
* a **pair**: ``(uid_a, uid_b)`` and ``label`` = P(a preferred): 1, 0, or 0.5
  for a tie (any value in [0, 1] is accepted as a soft target);

and carries the teacher that gave it and the iteration it was given in.

Methods that rank (PL, BT-Kwise) store rankings; the pairwise methods store
pairs.  BT-Kwise does *not* store its rank-broken pairs: the trainer breaks
rankings with :func:`rankrl.reward.losses.rank_break` at train time, so one
dataset format serves every method and the full rankings stay available (for
audits, or to train a PL model on BT-Kwise's labels).

The dataset keeps the input of every labelled frame keyed by uid: the JPEG bytes
(image reward) or the state vector (state reward).  Labels therefore stay
usable after the replay buffer overwrites the frame.

``save(dir)`` writes ``meta.json`` (format, input kind, teacher names) and two
``.npz`` files of plain arrays (``labels.npz``, ``inputs.npz``); ``load(dir)``
reads them back with ``allow_pickle=False``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

INPUT_KINDS = ("jpeg", "state")
_FORMAT = "rankrl-preferences"
_VERSION = 1

Inputs = Sequence[bytes] | Sequence[np.ndarray] | np.ndarray | Mapping[int, bytes | np.ndarray]


@dataclass(frozen=True)
class RankingTable:
    """All rankings of one size K, as arrays."""

    uids: np.ndarray  # int64 [n, K], in the order shown
    order: np.ndarray  # int64 [n, K], positions into uids, best -> worst
    teacher: np.ndarray  # int64 [n], index into PreferenceDataset.teacher_names
    iteration: np.ndarray  # int64 [n]
    tiers: np.ndarray  # int64 [n, K], tier of each rank position (arange(K) when strict)


@dataclass(frozen=True)
class PairTable:
    """All pairs, as arrays."""

    uids: np.ndarray  # int64 [n, 2]: (a, b)
    label: np.ndarray  # float32 [n]: P(a preferred)
    teacher: np.ndarray  # int64 [n]
    iteration: np.ndarray  # int64 [n]


class PreferenceDataset:
    """Rankings and pairs over frame uids, plus each labelled frame's input.

    A frame is stored once, under its uid, however many labels name it; the reward
    trainer reads the labels as tables (:meth:`ranking_tables`, :meth:`pair_table`).

    Args:
        input_kind: ``"jpeg"`` (encoded frames) or ``"state"`` (state vectors); None:
            set by the first input added.

    Raises:
        ValueError: an unknown ``input_kind``.
    """

    def __init__(self, input_kind: str | None = None):
        if input_kind is not None and input_kind not in INPUT_KINDS:
            raise ValueError(f"invalid input_kind {input_kind!r} (expected one of {list(INPUT_KINDS)})")
        self._version = 0  # bumped on every change; lets readers cache derived arrays
        self._reset(input_kind)

    def _reset(self, input_kind: str | None) -> None:
        self.input_kind: str | None = input_kind
        self._rank_uids: list[np.ndarray] = []
        self._rank_order: list[np.ndarray] = []
        self._rank_tiers: list[np.ndarray] = []
        self._rank_teacher: list[int] = []
        self._rank_iter: list[int] = []
        self._pair_uids: list[tuple[int, int]] = []
        self._pair_label: list[float] = []
        self._pair_teacher: list[int] = []
        self._pair_iter: list[int] = []
        self.teacher_names: list[str] = []
        self._inputs: dict[int, bytes | np.ndarray] = {}
        self._state_dim: int | None = None
        self._version += 1

    # ------------------------------------------------------------------ adding labels

    def add_ranking(
        self,
        uids: Sequence[int],
        order: Sequence[int],
        teacher: str,
        iteration: int,
        inputs: Inputs,
        tiers: Sequence[int] | None = None,
    ) -> None:
        """Add one ranking.

        Args:
            uids: the K >= 2 distinct frame uids, in the order they were shown.
            order: positions into ``uids`` from best to worst (a permutation of 0..K-1).
            teacher: name of the teacher that ranked them.
            iteration: feedback iteration the label was given in.
            inputs: the K inputs aligned with ``uids`` (JPEG bytes or state vectors),
                or a mapping uid -> input covering them.
            tiers: for a weak order, the tier of each rank position: starts at 0 and
                rises by 0 (tied with the previous) or 1, with at least two tiers.
                None: a strict ranking.

        Raises:
            ValueError: a malformed uid list, order, tiers, iteration, teacher or input.
        """
        uid_arr = self._check_uids(uids)
        k = len(uid_arr)
        order_arr = np.asarray(order, dtype=np.int64).reshape(-1)
        if order_arr.shape != (k,) or not np.array_equal(np.sort(order_arr), np.arange(k)):
            raise ValueError(f"order must be a permutation of 0..{k - 1} (positions into uids), got {list(order)}")
        tier_arr = np.arange(k, dtype=np.int64) if tiers is None else np.asarray(tiers, dtype=np.int64).reshape(-1)
        steps = np.diff(tier_arr)
        if tier_arr.shape != (k,) or tier_arr[0] != 0 or not np.isin(steps, (0, 1)).all() or tier_arr[-1] < 1:
            raise ValueError(
                f"tiers must give each of the {k} rank positions a tier, starting at 0 and rising by 0 or 1, "
                f"with at least two tiers; got {list(tiers or [])}"
            )
        iteration = self._check_iteration(iteration)
        self._check_teacher(teacher)
        self._store_inputs(uid_arr, inputs)  # validates every input before storing any
        self._rank_uids.append(uid_arr)
        self._rank_order.append(order_arr)
        self._rank_tiers.append(tier_arr)
        self._rank_teacher.append(self._teacher_index(teacher))
        self._rank_iter.append(iteration)
        self._version += 1

    def add_pair(
        self, uid_a: int, uid_b: int, label: float, teacher: str, iteration: int, inputs: Inputs
    ) -> None:
        """Add one pair.

        Args:
            uid_a: the first frame's uid.
            uid_b: the second frame's uid (distinct from ``uid_a``).
            label: P(a preferred): 1, 0, or 0.5 for a tie.
            teacher: name of the teacher that compared them.
            iteration: feedback iteration the label was given in.
            inputs: the two inputs aligned with the uids, or a mapping uid -> input.

        Raises:
            ValueError: equal uids, a label outside [0, 1], a bad iteration, teacher or input.
        """
        uid_arr = self._check_uids([uid_a, uid_b])
        if isinstance(label, bool) or not isinstance(label, (int, float, np.floating, np.integer)) or not (
            0.0 <= float(label) <= 1.0
        ):
            raise ValueError(f"pair label must be a number in [0, 1] (1: a preferred, 0: b, 0.5: tie), got {label!r}")
        iteration = self._check_iteration(iteration)
        self._check_teacher(teacher)
        self._store_inputs(uid_arr, inputs)
        self._pair_uids.append((int(uid_arr[0]), int(uid_arr[1])))
        self._pair_label.append(float(label))
        self._pair_teacher.append(self._teacher_index(teacher))
        self._pair_iter.append(iteration)
        self._version += 1

    # ------------------------------------------------------------------ reading

    def __len__(self) -> int:
        return self.num_rankings + self.num_pairs

    @property
    def num_rankings(self) -> int:
        return len(self._rank_uids)

    @property
    def num_pairs(self) -> int:
        return len(self._pair_uids)

    @property
    def num_frames(self) -> int:
        """Distinct labelled frames (inputs kept)."""
        return len(self._inputs)

    @property
    def frames_shown(self) -> int:
        """Frames shown to teachers over all labels (K per ranking, 2 per pair)."""
        return int(sum(len(u) for u in self._rank_uids)) + 2 * self.num_pairs

    @property
    def version(self) -> int:
        """Changes whenever a label is added or the dataset is loaded."""
        return self._version

    @property
    def state_dim(self) -> int | None:
        return self._state_dim

    def uids(self) -> np.ndarray:
        """Sorted uids of all labelled frames, int64 [U]."""
        return np.fromiter(sorted(self._inputs), dtype=np.int64, count=len(self._inputs))

    def has_uids(self, uids: Sequence[int] | np.ndarray) -> np.ndarray:
        """bool [N]: which of ``uids`` are labelled frames (e.g. to hold them out of a Kendall-tau check)."""
        return np.isin(np.asarray(uids, dtype=np.int64), self.uids())

    def inputs(self, uids: Sequence[int] | np.ndarray) -> list[bytes] | np.ndarray:
        """The stored inputs of ``uids``: a list of JPEG bytes, or float32 [N, D] states."""
        try:
            items = [self._inputs[int(u)] for u in np.asarray(uids).reshape(-1)]
        except KeyError as err:
            raise KeyError(f"uid {err.args[0]} is not a labelled frame of this dataset") from None
        if self.input_kind == "state":
            return np.stack(items).astype(np.float32) if items else np.zeros((0, self._state_dim or 0), np.float32)
        return items  # type: ignore[return-value]

    def ranking_tables(self) -> dict[int, RankingTable]:
        """Rankings grouped by their size K (a run normally has one K)."""
        tables: dict[int, RankingTable] = {}
        sizes = np.array([len(u) for u in self._rank_uids], dtype=np.int64)
        for k in np.unique(sizes):
            idx = np.flatnonzero(sizes == k)
            tables[int(k)] = RankingTable(
                uids=np.stack([self._rank_uids[i] for i in idx]),
                order=np.stack([self._rank_order[i] for i in idx]),
                teacher=np.asarray(self._rank_teacher, dtype=np.int64)[idx],
                iteration=np.asarray(self._rank_iter, dtype=np.int64)[idx],
                tiers=np.stack([self._rank_tiers[i] for i in idx]),
            )
        return tables

    def pair_table(self) -> PairTable:
        return PairTable(
            uids=np.asarray(self._pair_uids, dtype=np.int64).reshape(-1, 2),
            label=np.asarray(self._pair_label, dtype=np.float32),
            teacher=np.asarray(self._pair_teacher, dtype=np.int64),
            iteration=np.asarray(self._pair_iter, dtype=np.int64),
        )

    # ------------------------------------------------------------------ persistence

    def save(self, directory: str | Path) -> None:
        """Write the dataset to ``directory`` (created if needed) as JSON + npz files, no pickles."""
        path = Path(directory)
        path.mkdir(parents=True, exist_ok=True)
        k = np.array([len(u) for u in self._rank_uids], dtype=np.int64)
        flat = lambda parts: np.concatenate(parts) if parts else np.zeros(0, np.int64)
        pairs = self.pair_table()
        labels = {
            "ranking_k": k,
            "ranking_uids": flat(self._rank_uids),
            "ranking_order": flat(self._rank_order),
            "ranking_tiers": flat(self._rank_tiers),
            "ranking_teacher": np.asarray(self._rank_teacher, dtype=np.int64),
            "ranking_iteration": np.asarray(self._rank_iter, dtype=np.int64),
            "pair_uids": pairs.uids,
            "pair_label": pairs.label,
            "pair_teacher": pairs.teacher,
            "pair_iteration": pairs.iteration,
        }
        uids = self.uids()
        if self.input_kind == "state":
            dim = self._state_dim or 0
            inputs = {"uids": uids, "states": np.asarray(self.inputs(uids), np.float32).reshape(-1, dim)}
        else:
            blobs = [self._inputs[int(u)] for u in uids]
            lengths = np.array([len(b) for b in blobs], dtype=np.int64)
            data = np.frombuffer(b"".join(blobs), dtype=np.uint8)  # type: ignore[arg-type]
            inputs = {"uids": uids, "data": data, "offsets": np.concatenate([[0], np.cumsum(lengths)])}
        meta = {
            "format": _FORMAT,
            "version": _VERSION,
            "input_kind": self.input_kind,
            "state_dim": self._state_dim,
            "teachers": self.teacher_names,
            "num_rankings": self.num_rankings,
            "num_pairs": self.num_pairs,
        }
        _atomic_npz(path / "labels.npz", labels)
        _atomic_npz(path / "inputs.npz", inputs)
        _atomic_text(path / "meta.json", json.dumps(meta, indent=2) + "\n")

    def load(self, directory: str | Path) -> PreferenceDataset:
        """Replace this dataset's contents with the one saved in ``directory``; returns ``self``."""
        path = Path(directory)
        meta_file = path / "meta.json"
        if not meta_file.is_file():
            raise FileNotFoundError(f"no saved preference dataset in {path} (missing meta.json)")
        meta = json.loads(meta_file.read_text())
        if meta.get("format") != _FORMAT or meta.get("version") != _VERSION:
            raise ValueError(
                f"{meta_file} is not a {_FORMAT} v{_VERSION} file (format={meta.get('format')!r}, "
                f"version={meta.get('version')!r})"
            )
        with np.load(path / "labels.npz", allow_pickle=False) as z:
            labels = {key: z[key] for key in z.files}
        with np.load(path / "inputs.npz", allow_pickle=False) as z:
            stored = {key: z[key] for key in z.files}

        if meta["input_kind"] not in (None, *INPUT_KINDS):
            raise ValueError(f"{meta_file}: invalid input_kind {meta['input_kind']!r}")
        self._reset(meta["input_kind"])
        self.teacher_names = list(meta["teachers"])
        self._state_dim = meta["state_dim"]
        bounds = np.concatenate([[0], np.cumsum(labels["ranking_k"])])
        for i in range(len(labels["ranking_k"])):
            self._rank_uids.append(labels["ranking_uids"][bounds[i] : bounds[i + 1]].astype(np.int64))
            self._rank_order.append(labels["ranking_order"][bounds[i] : bounds[i + 1]].astype(np.int64))
            if "ranking_tiers" in labels:
                self._rank_tiers.append(labels["ranking_tiers"][bounds[i] : bounds[i + 1]].astype(np.int64))
            else:  # saved before weak orders existed: every ranking is strict
                self._rank_tiers.append(np.arange(bounds[i + 1] - bounds[i], dtype=np.int64))
        self._rank_teacher = labels["ranking_teacher"].tolist()
        self._rank_iter = labels["ranking_iteration"].tolist()
        self._pair_uids = [(int(a), int(b)) for a, b in labels["pair_uids"]]
        self._pair_label = labels["pair_label"].astype(float).tolist()
        self._pair_teacher = labels["pair_teacher"].tolist()
        self._pair_iter = labels["pair_iteration"].tolist()
        uids = stored["uids"].tolist()
        if self.input_kind == "state":
            self._inputs = {u: row for u, row in zip(uids, stored["states"].astype(np.float32))}
        else:
            data, offsets = stored["data"], stored["offsets"]
            self._inputs = {u: data[offsets[i] : offsets[i + 1]].tobytes() for i, u in enumerate(uids)}
        self._version += 1
        return self

    # ------------------------------------------------------------------ validation helpers

    def _check_uids(self, uids: Sequence[int]) -> np.ndarray:
        arr = np.asarray(uids)
        if arr.ndim != 1 or len(arr) < 2 or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"a label needs at least 2 integer frame uids, got {list(uids)}")
        if len(np.unique(arr)) != len(arr):
            raise ValueError(f"frame uids of one label must be distinct, got {arr.tolist()}")
        if (arr < 0).any():
            raise ValueError(f"frame uids are non-negative, got {arr.tolist()}")
        return arr.astype(np.int64)

    @staticmethod
    def _check_iteration(iteration: int) -> int:
        if isinstance(iteration, bool) or not isinstance(iteration, (int, np.integer)) or iteration < 0:
            raise ValueError(f"iteration must be a non-negative integer, got {iteration!r}")
        return int(iteration)

    @staticmethod
    def _check_teacher(teacher: str) -> None:
        if not isinstance(teacher, str) or not teacher:
            raise ValueError(f"teacher must be a non-empty name, got {teacher!r}")

    def _teacher_index(self, teacher: str) -> int:
        if teacher not in self.teacher_names:
            self.teacher_names.append(teacher)
        return self.teacher_names.index(teacher)

    def _store_inputs(self, uids: np.ndarray, inputs: Inputs) -> None:
        if isinstance(inputs, Mapping):
            missing = [int(u) for u in uids if int(u) not in inputs]
            if missing:
                raise ValueError(f"inputs lack the uids {missing}")
            items = [inputs[int(u)] for u in uids]
        else:
            items = list(inputs)
            if len(items) != len(uids):
                raise ValueError(f"got {len(items)} inputs for {len(uids)} uids; give one input per uid")
        kind, dim = self.input_kind, self._state_dim
        checked = []
        for value in items:
            kind, dim, value = _check_input(value, kind, dim)
            checked.append(value)
        for uid, value in zip(uids.tolist(), checked):
            old = self._inputs.get(uid)
            if old is not None and not _same_input(old, value):
                raise ValueError(f"frame uid {uid} was already stored with a different input; uids must be unique")
        self.input_kind, self._state_dim = kind, dim
        for uid, value in zip(uids.tolist(), checked):
            self._inputs.setdefault(uid, value)


def _check_input(value: object, kind: str | None, dim: int | None) -> tuple[str, int | None, bytes | np.ndarray]:
    """Validate one input against the dataset's kind (and state length); returns (kind, dim, stored value)."""
    if isinstance(value, (bytes, bytearray, memoryview)):
        this = "jpeg"
    elif isinstance(value, np.ndarray):
        this = "state"
    else:
        raise TypeError(f"an input must be JPEG bytes or a state vector (numpy array), got {type(value).__name__}")
    if kind is not None and this != kind:
        raise ValueError(f"this dataset holds {kind!r} inputs, got a {this!r} input")
    if this == "jpeg":
        data = bytes(value)  # type: ignore[arg-type]
        if data[:2] != b"\xff\xd8":
            raise ValueError("image inputs must be JPEG bytes (they do not start with the JPEG SOI marker)")
        return this, dim, data
    vec = np.asarray(value, dtype=np.float32).reshape(-1)
    dim = len(vec) if dim is None else dim
    if len(vec) != dim or not np.isfinite(vec).all():
        raise ValueError(f"state inputs must be finite vectors of length {dim}, got shape {value.shape}")  # type: ignore[union-attr]
    return this, dim, vec


def _same_input(a: bytes | np.ndarray, b: bytes | np.ndarray) -> bool:
    if isinstance(a, bytes):
        return a == b
    return np.array_equal(a, b)


def _atomic_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
    os.replace(tmp, path)


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
