"""`expertnav bench learn`: the report's structure on a budget of seconds, and its time-to numbers."""

import json

import pytest

from expertnav.bench.learn import LEARNERS, THRESHOLDS, LearnBudget, ratio, report, run_learn_bench, summarise, time_to


def _curve(successes, minutes_per_eval=1.0):
    return [{"minutes": (i + 1) * minutes_per_eval, "step": 1000 * (i + 1), "updates": 250 * (i + 1),
             "success": s} for i, s in enumerate(successes)]


def test_time_to_is_the_first_evaluation_at_the_level_and_none_when_never():
    c = _curve([0.1, 0.85, 0.7, 0.95])
    assert time_to(c, 0.8) == c[1]["minutes"]
    assert time_to(c, 0.9) == c[3]["minutes"]
    assert time_to(c, 0.99) is None


def test_ratio_bounds_a_learner_that_never_got_there():
    assert ratio(6.0, 2.0, 10.0) == {"ratio": 3.0, "at_least": None}
    assert ratio(None, 2.0, 10.0) == {"ratio": None, "at_least": 5.0}  # SB3 took more than the budget
    assert ratio(3.0, None, 10.0) == {"ratio": None, "at_least": None}


def test_report_keeps_a_seed_that_never_reached_and_ratios_only_whole_sets():
    b = LearnBudget(minutes=4.0)
    runs = {"ours": [summarise(_curve([0.5, 0.9]), b), summarise(_curve([0.2, 0.3]), b)],
            "sb3": [summarise(_curve([0.1, 0.8, 0.9]), b), summarise(_curve([0.0, 0.1]), b)]}
    res = report(runs, b, seeds=2)
    assert [r["reached"]["0.8"] for r in res["learners"]["ours"]] == [True, False]
    per = res["ratio_sb3_to_ours"]["0.8"]["per_seed"]
    assert per[0]["ratio"] == pytest.approx(time_to(runs["sb3"][0]["curve"], 0.8) / time_to(runs["ours"][0]["curve"], 0.8))
    assert per[1] == {"ratio": None, "at_least": None}
    assert res["ratio_sb3_to_ours"]["0.8"]["of_means"] is None  # seed 1 never got there


@pytest.mark.filterwarnings("ignore")
def test_a_budget_of_seconds_writes_the_report_and_resumes_without_training(tmp_path):
    pytest.importorskip("stable_baselines3")
    budget = LearnBudget(minutes=0.02, eval_every=320, eval_episodes=3, demos=2)
    res = run_learn_bench(tmp_path, seeds=1, budget=budget, progress=False)
    saved = json.loads((tmp_path / "learn.json").read_text())
    assert saved["learners"].keys() == set(LEARNERS) and (tmp_path / "learn.png").stat().st_size > 0
    assert len(saved["load_average"]["start"]) == 3 and saved["ratio_sb3_to_ours"].keys() == {str(t) for t in THRESHOLDS}
    for name in LEARNERS:
        (run,) = saved["learners"][name]
        assert run["curve"] and all(0.0 <= p["success"] <= 1.0 for p in run["curve"])
        minutes = [p["minutes"] for p in run["curve"]]
        assert minutes == sorted(minutes) and minutes[-1] >= budget.minutes  # ended by the training clock
        for t in THRESHOLDS:  # a seed that never got there is reported as such
            got = [p["minutes"] for p in run["curve"] if p["success"] >= t]
            assert run["time_to"][str(t)] == (got[0] if got else None)
            assert run["reached"][str(t)] == bool(got)
    assert (tmp_path / "runs" / "ours" / "seed_0" / "done.json").exists()
    with pytest.raises(ValueError, match="--resume"):
        run_learn_bench(tmp_path, seeds=1, budget=budget, progress=False)
    again = run_learn_bench(tmp_path, seeds=1, budget=budget, resume=True, progress=False)
    assert again["learners"] == res["learners"]  # the finished runs' curves, not new runs
    assert saved["ratio_sb3_to_ours"] == res["ratio_sb3_to_ours"]
    with pytest.raises(ValueError, match="trained with"):  # a finished run of another budget is not reused
        run_learn_bench(tmp_path, seeds=1, budget=budget._replace(minutes=0.03), resume=True, progress=False)
