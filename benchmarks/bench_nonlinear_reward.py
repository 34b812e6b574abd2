"""The cost of the non-linear expert reward per training step, beside the linear one and the step itself.

    .venv/bin/python benchmarks/bench_nonlinear_reward.py [--model FILE] [--seconds 1] [--batch 16 64 256]
        [--out benchmarks/results/nonlinear_reward.json]

A training step of the recipe rewards one batch of env transitions (``env.num_envs`` = 16) with
``reward(obs, vw, next_obs, goal, collision)``. For each ``--batch`` B this times one call of the
'expert' reward (eqs 10-14 around the linear models) and of 'expert_nonlinear' (the same around
the MLP of ``--model``, default: random weights of the default architecture, which cost the same),
on one thread, as the median process CPU time per call over blocks filling ``--seconds``; and, for scale, one step of the
simulator's 16 envs in training_arena. Prints one JSON object and writes it to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _record import machine, write  # noqa: E402


def _per_call(fn, seconds: float) -> float:
    """Median process CPU seconds per call of ``fn`` over blocks of calls filling ``seconds`` (CPU time: the
    steadier figure on a shared machine)."""
    import numpy as np

    fn()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < 0.05:
        fn()
        n += 1
    block, times, end = max(1, n), [], time.perf_counter() + seconds
    while time.perf_counter() < end or len(times) < 5:
        t = time.process_time()
        for _ in range(block):
            fn()
        times.append((time.process_time() - t) / block)
    return float(np.median(times))


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=None, help="nonlinear.yaml of `expertnav fit --model nonlinear`")
    p.add_argument("--seconds", type=float, default=1.0)
    p.add_argument("--batch", type=int, nargs="+", default=[16, 64, 256])
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "nonlinear_reward.json"))
    a = p.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import numpy as np

    from expertnav.core.sim import BatchSim
    from expertnav.core.worlds import load_world
    from expertnav.method.nonlinear import NonlinearExpert, NonlinearFitConfig, load_model
    from expertnav.method.rewards import make_reward

    if a.model:
        model = load_model(a.model)
    else:
        rng = np.random.default_rng(0)
        sizes = (2, *NonlinearFitConfig().hidden, 2)
        model = NonlinearExpert(np.zeros(2), np.ones(2), [rng.normal(0, 0.5, (i, o)) for i, o in zip(sizes, sizes[1:])],
                                [np.zeros(o) for o in sizes[1:]])
    linear, nonlinear = make_reward("expert"), make_reward("expert_nonlinear", model=model)
    rows = {}
    for B in a.batch:
        sim = BatchSim(load_world("training_arena"), num_envs=B)
        obs = sim.reset(seeds=list(range(B)))
        rng = np.random.default_rng(B)
        vw = np.stack([rng.uniform(0, 1, B), rng.uniform(-1, 1, B)], 1)
        no = np.zeros(B, bool)
        rows[B] = {"expert_us": 1e6 * _per_call(lambda: linear(obs, vw, obs, no, no), a.seconds),
                   "expert_nonlinear_us": 1e6 * _per_call(lambda: nonlinear(obs, vw, obs, no, no), a.seconds)}
        if B == 16:
            def step():
                res = sim.step(vw)
                if (res.goal | res.collision | res.truncated).any():
                    sim.reset(mask=res.goal | res.collision | res.truncated)

            rows[B]["sim_step_us"] = 1e6 * _per_call(step, a.seconds)
    out = {"per_call": {str(B): r for B, r in rows.items()},
           "model": a.model or f"random weights, hidden {list(NonlinearFitConfig().hidden)}",
           "meta": machine()}
    write(out, a.out)
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
