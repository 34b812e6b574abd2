"""Replay buffers of section 4.2: the experience buffer H (FIFO ring), a fixed buffer (transitions
that never evict: the paper's method fills one with the expert's, E), and the sampler that builds
each training batch from h_batch samples of H and e_batch samples of the fixed buffer.

A transition (eq 17) is ``(s_t, a_t, r_t, s_{t+1}, d_{t+1})``, stored as float32 arrays:
``obs`` (N, 24), ``act`` (N, 2) in actor space ``[-1, 1]^2``, ``rew`` (N,), ``next_obs`` (N, 24),
``done`` (N,) with 1 for a terminal next state (goal or collision; a truncation is not done),
``horizon`` (N,): the number of env steps m between ``obs`` and ``next_obs`` (1 for the paper's
one-step transitions; an n-step transition (:mod:`expertnav.core.nstep`) sums m <= n discounted rewards
in ``rew`` and is bootstrapped with gamma^m).
Samples are dicts with exactly these keys (plus ``extra`` (B,) bool from :class:`MixedSampler`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Optional, Union

import numpy as np

from expertnav.core.constants import ACT_DIM, OBS_DIM

FIELDS = ("obs", "act", "rew", "next_obs", "done", "horizon")
Batch = dict[str, np.ndarray]


def _field_shapes(obs_dim: int, act_dim: int) -> dict[str, tuple[int, ...]]:
    return {"obs": (obs_dim,), "act": (act_dim,), "rew": (), "next_obs": (obs_dim,), "done": (), "horizon": ()}


def _as_rows(name: str, value: Any, n: Optional[int], shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as float32 ``(n, *shape)``; ``n`` None takes the row count from ``value``.

    One unbatched row (``value.shape == shape``) becomes one row; scalar fields also accept (n, 1).
    """
    a = np.asarray(value, dtype=np.float32)
    if a.shape == shape:
        a = a[None]
    elif shape == () and a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.shape[1:] != shape or (n is not None and a.shape[0] != n):
        want = ("N" if n is None else n,) + shape
        raise ValueError(f"{name}: expected shape {want}, got {np.shape(value)}")
    return a


def _stored_fields(src: Mapping[str, Any], present) -> dict[str, Any]:
    """The buffer fields of a saved state or ``.npz`` file; ``horizon`` is optional (files
    written before n-step returns hold one-step transitions)."""
    return {k: src[k] for k in FIELDS if k != "horizon" or k in present}


class TransitionStore:
    """Preallocated float32 arrays of transitions; the first ``size`` rows are valid."""

    def __init__(self, capacity: int, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        self.capacity = int(capacity)
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self._shapes = _field_shapes(obs_dim, act_dim)
        # np.zeros: pages are committed only when written, so a 1e6 buffer costs what it holds.
        self.data: dict[str, np.ndarray] = {
            k: np.zeros((self.capacity,) + s, dtype=np.float32) for k, s in self._shapes.items()
        }
        self.size = 0

    def __len__(self) -> int:
        return self.size

    def _check(self, obs, act, rew, next_obs, done, horizon=None) -> dict[str, np.ndarray]:
        rows = _as_rows("obs", obs, None, self._shapes["obs"])
        n = rows.shape[0]
        out = {"obs": rows}
        if horizon is None:
            horizon = np.ones(n, dtype=np.float32)
        for k, v in (("act", act), ("rew", rew), ("next_obs", next_obs), ("done", done), ("horizon", horizon)):
            out[k] = _as_rows(k, v, n, self._shapes[k])
        return out

    def sample(self, n: int, rng: np.random.Generator) -> Batch:
        """``n`` transitions drawn uniformly with replacement (new arrays, float32)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty buffer")
        idx = rng.integers(0, self.size, size=n)
        return {k: v[idx] for k, v in self.data.items()}

    def arrays(self) -> Batch:
        """Views of the valid rows, in storage order."""
        return {k: v[: self.size] for k, v in self.data.items()}

    # -- checkpoints: only the filled part is saved
    def state_dict(self) -> dict[str, Any]:
        """Copies of the filled rows (storage order) and the counters."""
        state: dict[str, Any] = {k: v[: self.size].copy() for k, v in self.data.items()}
        state.update(self._counters())
        return state

    def _counters(self) -> dict[str, Any]:
        return {"size": self.size, "capacity": self.capacity}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        size = int(state["size"])
        if size > self.capacity:
            raise ValueError(f"state holds {size} transitions, capacity is {self.capacity}")
        for k in FIELDS:
            if k == "horizon" and k not in state:  # checkpoints written before n-step returns
                self.data[k][:size] = 1.0
                continue
            a = np.asarray(state[k], dtype=np.float32)
            if a.shape != (size,) + self._shapes[k]:
                raise ValueError(f"{k}: expected shape {(size,) + self._shapes[k]}, got {a.shape}")
            self.data[k][:size] = a
        self.size = size

    def save(self, path: Union[str, Path]) -> Path:
        """Write :meth:`state_dict` to an ``.npz`` file (uncompressed); returns the path."""
        path = Path(path)
        state = self.state_dict()
        np.savez(path, **{k: np.asarray(v) for k, v in state.items()})
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    def load(self, path: Union[str, Path]) -> None:
        """Read a file written by :meth:`save`."""
        with np.load(path) as z:
            self.load_state_dict({k: z[k] for k in z.files})


class ReplayBuffer(TransitionStore):
    """Experience buffer H: a FIFO ring of the ``capacity`` (N_H) most recent transitions."""

    def __init__(self, capacity: int = 1_000_000, obs_dim: int = OBS_DIM, act_dim: int = ACT_DIM) -> None:
        super().__init__(capacity, obs_dim, act_dim)
        self.ptr = 0  #: next row to write

    def add(self, obs, act, rew, next_obs, done, horizon=None) -> None:
        """Append a batch of N transitions (arrays (N, ...); one unbatched transition is fine;
        ``horizon`` None: one-step transitions).

        Overwrites the oldest rows once full; with N > capacity only the last ``capacity`` stay.
        """
        rows = self._check(obs, act, rew, next_obs, done, horizon)
        n = rows["obs"].shape[0]
        if n == 0:
            return
        if n > self.capacity:
            rows = {k: v[n - self.capacity:] for k, v in rows.items()}
            self.ptr = (self.ptr + n - self.capacity) % self.capacity
            n = self.capacity
        first = min(n, self.capacity - self.ptr)  # rows up to the end, then wrap to row 0
        for k, v in rows.items():
            self.data[k][self.ptr:self.ptr + first] = v[:first]
            if first < n:
                self.data[k][: n - first] = v[first:]
        self.ptr = (self.ptr + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def chronological(self) -> Batch:
        """Copies of the valid rows, oldest first."""
        if self.size < self.capacity:
            return {k: v[: self.size].copy() for k, v in self.data.items()}
        order = np.r_[self.ptr:self.capacity, 0:self.ptr]
        return {k: v[order] for k, v in self.data.items()}

    def _counters(self) -> dict[str, Any]:
        return {"size": self.size, "capacity": self.capacity, "ptr": self.ptr}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore rows in their storage order, so later sampling and overwriting match exactly."""
        super().load_state_dict(state)
        self.ptr = int(state.get("ptr", self.size % self.capacity))
        if self.size < self.capacity and self.ptr != self.size:
            raise ValueError(f"ptr {self.ptr} does not match a partly filled buffer of {self.size}")


class FixedBuffer(TransitionStore):
    """A fixed set of transitions, filled once; it never evicts (the extra batch source of
    :class:`MixedSampler`; the method's expert buffer E is one)."""

    @classmethod
    def from_arrays(cls, obs, act, rew, next_obs, done, horizon=None) -> "FixedBuffer":
        """A buffer holding exactly these N transitions (arrays (N, ...), act in actor space)."""
        obs = np.asarray(obs, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[0] < 1:
            raise ValueError(f"obs: expected shape (N, obs_dim) with N >= 1, got {obs.shape}")
        act = np.asarray(act, dtype=np.float32)
        buf = cls(obs.shape[0], obs.shape[1], act.shape[-1] if act.ndim == 2 else ACT_DIM)
        rows = buf._check(obs, act, rew, next_obs, done, horizon)
        for k, v in rows.items():
            buf.data[k][:] = v
        buf.size = buf.capacity
        return buf

    @classmethod
    def from_state_dict(cls, state: Mapping[str, Any]) -> "FixedBuffer":
        return cls.from_arrays(**_stored_fields(state, state.keys()))

    @classmethod
    def from_file(cls, path: Union[str, Path]) -> "FixedBuffer":
        with np.load(path) as z:
            return cls.from_arrays(**_stored_fields(z, z.files))


class MixedSampler:
    """Each batch: h_batch transitions from H, then e_batch from the fixed buffer ``e``, concatenated
    (section 4.2, where ``e`` is the expert buffer E).

    ``e_batch = 0`` takes H alone (``e`` may then be None). The numpy Generator ``rng`` is held
    here, so a run's batches follow from its seed; :meth:`state_dict` saves it for resuming.

    With ``e_batch_start`` (not in the paper), the fixed buffer's share starts at that many of the
    batch and falls linearly to ``e_batch`` over the first ``anneal`` batches, the batch size
    ``h_batch + e_batch`` staying the same: batch k takes
    ``round(e_batch_start + (e_batch - e_batch_start) * min(1, k / anneal))`` from ``e``.
    """

    def __init__(self, h: ReplayBuffer, e: Optional[FixedBuffer] = None, h_batch: int = 40,
                 e_batch: int = 2, rng: Union[np.random.Generator, int, None] = None,
                 e_batch_start: Optional[int] = None, anneal: int = 0) -> None:
        if h_batch < 0 or e_batch < 0 or h_batch + e_batch == 0:
            raise ValueError(f"need h_batch, e_batch >= 0 and a non-empty batch, got {h_batch}, {e_batch}")
        if (e_batch > 0 or e_batch_start) and (e is None or len(e) == 0):
            raise ValueError("e_batch > 0 needs a non-empty fixed buffer (the expert buffer E)")
        if e_batch_start is not None and not 0 <= e_batch_start <= h_batch + e_batch:
            raise ValueError(f"e_batch_start must be in [0, h_batch + e_batch], got {e_batch_start}")
        if anneal < 0:
            raise ValueError(f"anneal must be >= 0, got {anneal}")
        self.h, self.e = h, e
        self.h_batch, self.e_batch = int(h_batch), int(e_batch)
        self.e_batch_start, self.anneal = e_batch_start, int(anneal)
        self.drawn = 0  #: batches sampled so far (the annealing's clock)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    @property
    def batch_size(self) -> int:
        return self.h_batch + self.e_batch

    def e_share(self, k: int) -> int:
        """Samples from ``e`` in batch ``k`` (0-based): ``e_batch``, or the annealed share."""
        if self.e_batch_start is None:
            return self.e_batch
        f = 1.0 if self.anneal == 0 else min(1.0, k / self.anneal)
        return int(round(self.e_batch_start + (self.e_batch - self.e_batch_start) * f))

    def sample(self) -> Batch:
        """obs (B, 24), act (B, 2), rew (B,), next_obs (B, 24), done (B,), extra (B,) bool;
        B = h_batch + e_batch, rows ``[:B - e]`` from H and the last ``e`` (:meth:`e_share`) from
        the fixed buffer."""
        n_e = self.e_share(self.drawn)
        self.drawn += 1
        return self._draw(self.batch_size - n_e, n_e)

    def _draw(self, n_h: int, n_e: int) -> Batch:
        if n_e == 0:
            out = self.h.sample(n_h, self.rng)
        elif n_h == 0:
            out = self.e.sample(n_e, self.rng)
        else:
            hb = self.h.sample(n_h, self.rng)
            eb = self.e.sample(n_e, self.rng)
            out = {k: np.concatenate([hb[k], eb[k]]) for k in FIELDS}
        out["extra"] = np.r_[np.zeros(n_h, bool), np.ones(n_e, bool)]
        return out

    def state_dict(self) -> dict[str, Any]:
        """The Generator's state and the batches drawn (the buffers checkpoint themselves)."""
        return {"rng": self.rng.bit_generator.state, "h_batch": self.h_batch, "e_batch": self.e_batch,
                "drawn": self.drawn}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.drawn = int(state.get("drawn", 0))
