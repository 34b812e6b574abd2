"""A run folder's bookkeeping: what shows it holds a run, config differences, the lock that keeps a
second trainer out, and trimming ``metrics.jsonl`` and the TensorBoard events back to the
checkpoint a run resumes from.

A run killed after its checkpoint at env step S (U updates) has logged past it. The resumed run
logs those steps again (bit for bit the same values), so :func:`trim_logs` first drops every
record after the checkpoint: ``metrics.jsonl`` records with ``step > S`` and TensorBoard events
after it. The TensorBoard tags count env steps (``train/``, ``eval/``) or updates (``q/``), so a
single ``SummaryWriter(purge_step=...)`` cannot do this: it purges every tag from one step on.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path
from typing import Any, Iterator, Mapping, Optional

from expertnav.core.config import Config, deep_update, to_dict
from expertnav.core.fileio import atomic_write

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows: no lock there
    fcntl = None

#: config keys a resumed run may change: the budget, and the device (not bit for bit across devices)
RESUMABLE_CHANGES = ("train.steps", "agent.device")
UPDATE_TAGS = ("q/",)  #: TensorBoard tag prefixes whose step is the update count, not the env step


def run_files(out: str | Path) -> list[str]:
    """The files of ``out`` that show it already holds (part of) a run, relative to it."""
    out = Path(out)
    found = [n for n in ("checkpoints/state.pt", "checkpoints/latest.pt", "done.json") if (out / n).exists()]
    metrics = out / "metrics.jsonl"
    if metrics.is_file() and metrics.stat().st_size > 0:
        found.append("metrics.jsonl")
    return found


@contextlib.contextmanager
def run_lock(out: str | Path) -> Iterator[None]:
    """Hold ``out/.lock`` while training into ``out`` (created if need be); a second process that
    tries to train into the same folder gets a ValueError instead of interleaving its logs and
    checkpoints with the first one's. The lock goes with the process, however it ends. While it is
    held, the temp files a killed writer left in ``checkpoints/`` are removed."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / ".lock", "a") as f:
        if fcntl is not None:
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise ValueError(f"{out} is being trained by another process; wait for it to end or choose "
                                 f"another --out") from None
        for tmp in (out / "checkpoints").glob(".*.tmp"):  # a checkpoint write cut short by a kill
            tmp.unlink(missing_ok=True)
        yield


def config_diff(a: Any, b: Any, prefix: str = "") -> list[str]:
    """Dotted keys (``train.steps``) where two plain config dicts differ."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out: list[str] = []
        for k in sorted(set(a) | set(b), key=str):
            out += config_diff(a.get(k), b.get(k), f"{prefix}{k}.")
        return out
    return [] if a == b else [prefix.rstrip(".") or "<config>"]


def with_defaults(stored: Mapping) -> dict:
    """A stored config dict with the keys it lacks at their defaults, as loading it gives them:
    a run written before a key was added to the schema (``agent.network``) ran with its default."""
    return deep_update(to_dict(Config()), dict(stored))


def changed_keys(stored: Mapping, wanted: Mapping, allowed: tuple[str, ...] = RESUMABLE_CHANGES) -> str:
    """The keys where a run's ``stored`` config dict differs from the ``wanted`` one, those in
    ``allowed`` aside, as a phrase for an error message ('train.seed', or the first five and how
    many more); '' when there are none. Keys ``stored`` lacks count as their defaults
    (:func:`with_defaults`)."""
    keys = [k for k in config_diff(with_defaults(stored), wanted) if k not in allowed]
    return ", ".join(keys[:5]) + (f" and {len(keys) - 5} more" if len(keys) > 5 else "")


def stored_config(run_dir: str | Path) -> Optional[dict]:
    """The resolved config a run wrote (``RUN_DIR/config.yaml``) as a dict, or None if it has none."""
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        return None
    import yaml

    return yaml.safe_load(path.read_text()) or {}


def trim_logs(run_dir: str | Path, step: int, updates: int) -> Optional[dict]:
    """Drop the ``metrics.jsonl`` records after env step ``step`` and the TensorBoard events after
    ``step`` / ``updates`` (per tag, see the module docstring). Returns the evaluation record
    logged at ``step`` itself, if any (a resumed run that has nothing left to train reports it
    instead of evaluating twice)."""
    run_dir = Path(run_dir)
    last_eval = _trim_metrics(run_dir / "metrics.jsonl", step)
    tb = run_dir / "tb"
    if tb.is_dir():
        _trim_events(tb, step, updates)
    return last_eval if step > 0 else None


def _trim_metrics(path: Path, step: int) -> Optional[dict]:
    if not path.is_file():
        return None
    kept, last_eval = [], None
    for line in path.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:  # the half-written last line of a killed run
            continue
        if rec.get("step", 0) <= step:
            kept.append(line)
            if rec.get("kind") == "eval" and rec.get("step") == step:
                last_eval = rec
    atomic_write(path, lambda f: f.writelines(f"{line}\n" for line in kept))  # keeps the file's mode
    return last_eval


def _trim_events(tb: Path, step: int, updates: int) -> None:
    """Rewrite the event files of ``tb`` as one file (the first one's name, so that it sorts before
    the next writer's) without the events after ``step`` (``updates`` for :data:`UPDATE_TAGS`)."""
    files = sorted(tb.glob("events.out.tfevents.*"))
    if not files:
        return
    from tensorboard.backend.event_processing.event_file_loader import LegacyEventFileLoader
    from tensorboard.summary.writer.record_writer import RecordWriter

    def write(f) -> None:
        writer, version_written = RecordWriter(f), False
        for path in files:
            for ev in LegacyEventFileLoader(str(path)).Load():  # stops at a truncated last record
                if ev.HasField("file_version"):
                    if version_written:
                        continue
                    version_written = True
                elif ev.HasField("summary"):
                    keep = [v for v in ev.summary.value
                            if ev.step <= (updates if v.tag.startswith(UPDATE_TAGS) else step)]
                    if not keep:
                        continue
                    if len(keep) < len(ev.summary.value):
                        del ev.summary.value[:]
                        ev.summary.value.extend(keep)
                elif ev.step > step:  # session logs and the like from after the checkpoint
                    continue
                writer.write(ev.SerializeToString())

    atomic_write(files[0], write, binary=True)
    for path in files[1:]:
        path.unlink()
