"""Statistics over seeds for the comparison's report: mean and 95% confidence interval, the step
at which a run's mean Q saturates, and verdicts on claims of the form "method A scores lowest".

Every value here is one number per seed (one run); a method's values are its seeds'. The
intervals are Student t intervals on those values, the comparisons Welch's t-test (unequal
variances) with its Welch–Satterthwaite degrees of freedom, both from :mod:`scipy.stats`.
"""

from __future__ import annotations

import math
import warnings
from typing import Iterable, Mapping, NamedTuple, Optional, Sequence

import numpy as np

LEVEL = 0.95  #: confidence level of every interval
Q_BAND = 0.05  #: mean Q is saturated while within this fraction of its plateau
Q_TAIL = 0.10  #: the plateau: the mean of q_mean over this last fraction of the train records

#: the rules as the report states them
Q_RULE = (f"a run's Q-saturation step is the first logged env step from which its mean Q (the train "
          f"records' q_mean) stays within {Q_BAND:.0%} of its final plateau, the plateau being the mean of "
          f"q_mean over the last {Q_TAIL:.0%} of its train records (rounded up, at least one record); a run "
          f"whose last record is itself outside that band never settled and scores its last record")
CLAIM_RULE = ("for a claim \"A is lowest\", A's per-seed values are compared with each other method's by "
              "Welch's t-test, with a 95% CI of the difference of means (A - other, Welch–Satterthwaite df): "
              "**holds** if A's mean is the lowest and every difference CI lies below 0; **does not hold** if "
              "another method's mean is lower with the difference CI excluding 0; otherwise **inconclusive** "
              "(the unresolved comparison is named); with fewer than 2 seeds for a method, "
              "**inconclusive (n < 2)**")

HOLDS, FAILS, OPEN, FEW = "holds", "does not hold", "inconclusive", "inconclusive (n < 2)"


class MeanCI(NamedTuple):
    """Mean of ``n`` values and its :data:`LEVEL` t interval [lo, hi] (NaN when ``n`` < 2)."""

    mean: float
    lo: float
    hi: float
    n: int


def _finite(values: Iterable[Optional[float]]) -> np.ndarray:
    """The finite numbers of ``values`` (None and NaN left out), shape (n,)."""
    x = np.array([v for v in values if v is not None], dtype=float)
    return x[np.isfinite(x)]


def mean_ci(values: Iterable[Optional[float]]) -> MeanCI:
    """Mean and Student t interval over ``values`` (one a seed; None and NaN left out)."""
    from scipy import stats

    x = _finite(values)
    n = len(x)
    if n == 0:
        return MeanCI(math.nan, math.nan, math.nan, 0)
    m = float(x.mean())
    if n == 1:
        return MeanCI(m, math.nan, math.nan, 1)
    sem = float(stats.sem(x))
    if sem == 0.0:  # identical seeds: t.interval refuses a zero scale
        return MeanCI(m, m, m, n)
    lo, hi = stats.t.interval(LEVEL, n - 1, loc=m, scale=sem)
    return MeanCI(m, float(lo), float(hi), n)


def format_ci(ci: MeanCI, digits: int = 2) -> str:
    """'m [lo, hi]'; 'm (n=1)' for one value (no interval); '-' for none."""
    if ci.n == 0:
        return "-"
    if ci.n == 1:
        return f"{ci.mean:.{digits}f} (n=1)"
    return f"{ci.mean:.{digits}f} [{ci.lo:.{digits}f}, {ci.hi:.{digits}f}]"


class Saturation(NamedTuple):
    """Where a run's mean Q saturated: the env step and the run's wall clock there (s)."""

    step: int
    wall: float


def q_saturation(records: Iterable[Mapping]) -> Optional[Saturation]:
    """The Q-saturation point of one run by :data:`Q_RULE`, from its metrics records (the "train"
    ones with a finite ``q_mean``, ``step`` and ``wall``; others are skipped); None without any."""
    rows = [(r["step"], r["wall"], r["q_mean"]) for r in records
            if r.get("kind") == "train" and all(r.get(k) is not None for k in ("step", "wall", "q_mean"))]
    a = np.array(rows, dtype=float).reshape(-1, 3)
    a = a[np.isfinite(a).all(axis=1)]
    if not len(a):
        return None
    a = a[np.argsort(a[:, 0], kind="stable")]  # (n, 3): step, wall, q_mean by step
    q = a[:, 2]
    plateau = q[-max(1, math.ceil(Q_TAIL * len(q))):].mean()
    outside = np.flatnonzero(np.abs(q - plateau) > Q_BAND * abs(plateau))
    # the record after the last one outside the band; the last record when that one is outside itself
    i = 0 if not len(outside) else min(int(outside[-1]) + 1, len(q) - 1)
    return Saturation(int(a[i, 0]), float(a[i, 1]))


class Verdict(NamedTuple):
    """A claim's verdict (:data:`HOLDS`, :data:`FAILS`, :data:`OPEN` or :data:`FEW`) and the
    statistic behind it, one line: the means, the deciding comparison, its CI and p-value."""

    verdict: str
    text: str


class Difference(NamedTuple):
    """Welch's comparison of A with ``other``: means, A - other with its CI, p-value, df."""

    other: str
    mean_a: float
    mean_b: float
    diff: float
    lo: float
    hi: float
    p: float
    df: float


def welch(a: Sequence[float], b: Sequence[float], other: str = "") -> Difference:
    """Welch's t-test of mean(a) - mean(b) and its :data:`LEVEL` CI (each at least 2 values).
    Two sets of identical values have no spread: the CI is the difference itself, p is NaN."""
    from scipy import stats

    a, b = _finite(a), _finite(b)
    diff = float(a.mean() - b.mean())
    if a.var() == 0.0 and b.var() == 0.0:
        return Difference(other, float(a.mean()), float(b.mean()), diff, diff, diff, math.nan, math.nan)
    with warnings.catch_warnings():  # one seedless spread (identical seeds) is exact, not a precision loss
        warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
        res = stats.ttest_ind(a, b, equal_var=False)
    ci = res.confidence_interval(LEVEL)
    return Difference(other, float(a.mean()), float(b.mean()), diff, float(ci.low), float(ci.high),
                      float(res.pvalue), float(res.df))


def _p(p: float) -> str:
    return "p = -" if math.isnan(p) else f"p = {p:.3g}"


def _diff_text(d: Difference, names: Mapping[str, str], who: str, digits: int) -> str:
    """'A m_a vs B m_b: difference d, 95% CI [lo, hi], Welch p = ...'."""
    f = f".{digits}f"
    return (f"{names.get(who, who)} {d.mean_a:{f}} vs {names.get(d.other, d.other)} {d.mean_b:{f}}: difference "
            f"{d.diff:{f}}, 95% CI [{d.lo:{f}}, {d.hi:{f}}], Welch {_p(d.p)}")


def lowest_claim(values_by_method: Mapping[str, Sequence[Optional[float]]], who: str,
                 names: Optional[Mapping[str, str]] = None, digits: int = 2) -> Verdict:
    """Whether ``who`` has the lowest values of ``values_by_method`` (method -> one value per
    seed), by :data:`CLAIM_RULE`. Methods without values are left out. ``names``: the methods'
    labels in the text."""
    names = names or {}
    vals = {m: _finite(v) for m, v in values_by_method.items()}
    vals = {m: v for m, v in vals.items() if len(v)}
    label = names.get(who, who)
    if who not in vals:
        return Verdict(OPEN, f"no values for {label}")
    others = [m for m in vals if m != who]
    if not others:
        return Verdict(OPEN, f"no other method to compare {label} with")
    few = [m for m in [who] + others if len(vals[m]) < 2]
    if few:
        counts = ", ".join(f"{names.get(m, m)} n={len(vals[m])}" for m in few)
        means = ", ".join(f"{names.get(m, m)} {vals[m].mean():.{digits}f}" for m in [who] + others)
        return Verdict(FEW, f"fewer than 2 seeds for {counts}; means {means}")
    diffs = [welch(vals[who], vals[m], m) for m in others]
    n = " (seeds: " + ", ".join(f"{names.get(m, m)} {len(vals[m])}" for m in [who] + others) + ")"
    lower = [d for d in diffs if d.lo > 0]  # significantly lower than who
    if lower:
        d = min(lower, key=lambda d: d.mean_b)
        return Verdict(FAILS, f"{names.get(d.other, d.other)} is significantly lower; "
                              + _diff_text(d, names, who, digits) + n)
    unresolved = [d for d in diffs if not (d.mean_a < d.mean_b and d.hi < 0)]
    if not unresolved:
        d = min(diffs, key=lambda d: d.mean_b)  # the closest competitor
        return Verdict(HOLDS, f"{label} lowest, closest competitor {names.get(d.other, d.other)}; "
                              + _diff_text(d, names, who, digits) + n)
    d = min(unresolved, key=lambda d: d.mean_b)
    return Verdict(OPEN, f"{label} vs {names.get(d.other, d.other)} not resolved; "
                         + _diff_text(d, names, who, digits) + n)
