"""Counter-based Gaussian noise: each environment has its own stream, drawn without a loop.

A sample is a pure function of (the environment's key, its scan counter, the beam index): the
SplitMix64 output of those (:func:`noise_hash`) picks one of :data:`TABLE_SIZE` equally likely
standard-normal values (the quantiles ``Phi^-1((i + 0.5) / TABLE_SIZE)``, a discretised N(0, 1)
reaching +-3.67). So env
k of a batch draws exactly the numbers a single env with the same seed draws, a batch step needs
no per-env RNG call, and the compiled step kernel (:mod:`expertnav.core.sim.kernels`) draws the same
numbers as :func:`gaussian` bit for bit (an integer hash and a table look-up, no libm call).
"""

from __future__ import annotations

import functools
import statistics

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)

TABLE_BITS = 12
TABLE_SIZE = 1 << TABLE_BITS  #: distinct normal values
TABLE_SHIFT = 64 - TABLE_BITS  #: a hash's top TABLE_BITS bits index the table


def splitmix64(x: np.ndarray) -> np.ndarray:
    """The splitmix64 finalizer, elementwise on a uint64 array (wrapping arithmetic)."""
    z = np.asarray(x, dtype=np.uint64) + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def seed_key(seed: int) -> np.uint64:
    """A 64-bit stream key from an integer seed."""
    return np.random.SeedSequence(int(seed)).generate_state(1, dtype=np.uint64)[0]


@functools.lru_cache(maxsize=1)
def normal_table() -> np.ndarray:
    """The (TABLE_SIZE,) float64 standard-normal quantiles the hash indexes (read-only)."""
    nd = statistics.NormalDist()
    t = np.array([nd.inv_cdf((i + 0.5) / TABLE_SIZE) for i in range(TABLE_SIZE)], dtype=np.float64)
    t.setflags(write=False)
    return t


def noise_hash(keys: np.ndarray, counters: np.ndarray, n: int) -> np.ndarray:
    """(N, n) uint64 hashes for envs with ``keys`` at ``counters``: output i = counter * n + beam of
    the SplitMix64 generator seeded with the env's key, splitmix64(key + i * golden)."""
    idx = counters.astype(np.uint64)[:, None] * np.uint64(n) + np.arange(n, dtype=np.uint64)[None, :]
    return splitmix64(keys.astype(np.uint64)[:, None] + idx * _GOLDEN)


def gaussian(keys: np.ndarray, counters: np.ndarray, n: int) -> np.ndarray:
    """Standard normals (N, n) for envs with ``keys`` (N,) uint64 at ``counters`` (N,) int."""
    return normal_table()[(noise_hash(keys, counters, n) >> np.uint64(TABLE_SHIFT)).astype(np.intp)]
