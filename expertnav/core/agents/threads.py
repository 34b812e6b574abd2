"""Thread counts for the parts of an update whose result does not depend on them.

On a CPU, some of an update's work gives the same bits on any number of threads: elementwise
kernels (Adam, the soft update), and batched products (``bmm``) over two or more members, which
MKL gives one member per thread. :class:`~expertnav.core.agents.td3.OffPolicyAgent` runs those on
``AgentConfig.parallel_threads`` threads (see :func:`parallel_threads`), and the actor's big
layers as products batched over blocks of output features
(:func:`expertnav.core.agents.networks._blocked_linear`). Everything else stays on the caller's
thread count, since a second thread splits a plain 2-D product's sums differently.
"""

from __future__ import annotations

import os
import warnings

import torch

from expertnav.core.config import AgentConfig


class ThreadCount:
    """``with ThreadCount(n):`` runs torch's CPU ops on at least ``n`` intra-op threads inside
    (the count is restored on exit). Not reentrant: one instance per ``with``."""

    __slots__ = ("n", "old")

    def __init__(self, n: int) -> None:
        self.n, self.old = n, 0

    def __enter__(self) -> None:
        self.old = torch.get_num_threads()
        if self.n > self.old:
            torch.set_num_threads(self.n)

    def __exit__(self, *exc) -> None:
        if self.n > self.old:
            torch.set_num_threads(self.old)


def cores() -> int:
    """The CPU cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def workers_flush_denormals(threads: int) -> bool:
    """Whether all of ``threads`` intra-op threads flush denormal numbers to zero as the calling
    thread does (``torch.set_flush_denormal(True)``, called here). It is a per-thread CPU flag
    that a thread copies when it is created: the pool threads that torch started before the flag
    was set keep denormals, and would make an update differ from the one-thread update."""
    if not torch.set_flush_denormal(True):
        return True  # no flag on this CPU: every thread keeps denormals alike
    with ThreadCount(threads):
        # the smallest float32 denormal, from its bits (a conversion would flush it here);
        # one chunk per thread
        x = torch.ones(threads * 65536, dtype=torch.int32).view(torch.float32)
        return int(torch.count_nonzero(x * 1.5)) == 0


def parallel_threads(cfg: AgentConfig) -> int:
    """The thread count for the thread-count-independent parts of an update
    (``cfg.parallel_threads``, at most the cores there are; 1 off the CPU or where the pool
    threads would not flush denormals, see :func:`workers_flush_denormals`)."""
    k = min(cfg.parallel_threads, cores())
    if k <= 1 or torch.device(cfg.device).type != "cpu":
        return 1
    if not workers_flush_denormals(k):
        warnings.warn(
            "torch's thread pool was started before torch.set_flush_denormal(True), so its threads "
            "keep denormal numbers and would change the results: the update stays on one thread "
            "(set AgentConfig.parallel_threads = 1 to silence this, or create the agent before other "
            "multi-threaded torch work)", RuntimeWarning, stacklevel=3)
        return 1
    return k
