"""The report's statistics over seeds, against hand computations."""

import math

import pytest

from expertnav.experiments.verdicts import FAILS, FEW, HOLDS, OPEN, format_ci, lowest_claim, mean_ci, q_saturation


def test_mean_ci_is_the_student_t_interval():
    m, lo, hi, n = mean_ci([1.0, 2.0, 3.0])
    # S.D. 1 (ddof 1), t_{0.975, 2} = 4.3027: half-width 4.3027 / sqrt(3) = 2.4841
    assert (m, n) == (2.0, 3)
    assert hi - m == pytest.approx(2.4841, abs=1e-4) and m - lo == pytest.approx(2.4841, abs=1e-4)
    assert format_ci(mean_ci([1.0, 2.0, 3.0])) == "2.00 [-0.48, 4.48]"


def test_mean_ci_of_one_value_has_no_interval():
    ci = mean_ci([4.0, None, math.nan])
    assert ci.n == 1 and ci.mean == 4.0 and math.isnan(ci.lo) and math.isnan(ci.hi)
    assert format_ci(ci) == "4.00 (n=1)" and format_ci(mean_ci([])) == "-"
    assert mean_ci([3.0, 3.0]) == (3.0, 3.0, 3.0, 2)  # no spread: the interval is the mean


def _records(q):
    recs = [{"kind": "train", "step": 0, "wall": 0.0, "q_mean": None}]  # warmup: no updates yet
    for k, v in enumerate(q, start=1):
        recs.append({"kind": "train", "step": 500 * k, "wall": 10.0 * k, "q_mean": v})
        recs.append({"kind": "eval", "step": 500 * k, "wall": 10.0 * k + 1, "success": 0.5})
    return recs


def test_q_saturates_where_the_curve_flattens():
    # rises to 10 at its 5th record, then stays within 5% of 9.85 (the plateau, the mean of the last 2 of 20 records)
    q = [2.0, 4.0, 6.0, 8.0, 10.0] + [10.3, 9.7] * 7 + [10.0]
    assert q_saturation(_records(q)) == (2500, 50.0)
    q[9] = 9.0  # one record 9% off the plateau (9.85) later: saturated after it
    assert q_saturation(_records(q)) == (5500, 110.0)


def test_q_that_never_settles_saturates_at_the_last_record():
    assert q_saturation(_records([float(k) for k in range(1, 11)])) == (5000, 100.0)  # still rising
    assert q_saturation(_records([5.0, 15.0] * 10)) == (10000, 200.0)  # swinging about its plateau
    assert q_saturation(_records([])) is None


def test_a_clearly_lowest_method_holds():
    v = lowest_claim({"a": [1.0, 1.1, 0.9], "b": [2.0, 2.2, 1.9], "c": [3.0, 3.1, 2.8]}, "a",
                     names={"a": "A", "b": "B"})
    assert v.verdict == HOLDS
    assert "closest competitor B" in v.text and "A 1.00 vs B 2.03" in v.text and "95% CI [-1" in v.text


def test_a_significantly_lower_competitor_refutes():
    v = lowest_claim({"a": [2.0, 2.1, 1.9], "b": [1.0, 1.1, 0.9], "c": [3.0, 3.1, 2.9]}, "a")
    assert v.verdict == FAILS and "b is significantly lower" in v.text and "difference 1.00" in v.text


def test_overlapping_seeds_are_inconclusive():
    # a's mean is lowest, but its comparison with b is not resolved
    v = lowest_claim({"a": [1.0, 2.0, 3.0], "b": [1.5, 2.5, 3.5], "c": [9.0, 9.1, 8.9]}, "a")
    assert v.verdict == OPEN and "a vs b not resolved" in v.text and "p = 0.573" in v.text


def test_fewer_than_two_seeds_is_inconclusive():
    v = lowest_claim({"a": [1.0], "b": [5.0]}, "a")
    assert v.verdict == FEW and "a n=1" in v.text
    assert lowest_claim({"a": [1.0, 1.1], "b": [5.0]}, "a").verdict == FEW  # a competitor's one seed too
    assert lowest_claim({"a": [], "b": [5.0, 6.0]}, "a").verdict == OPEN  # not run
