"""The buildings suite: held-out floors, the bundled tasks against the rule, the accounting."""

import json
from collections import Counter

import numpy as np
import pytest

from expertnav.core.buildings import CATEGORIES, EVAL_FLOOR_SEED0
from expertnav.core.controllers import go_to_goal
from expertnav.core.planning import GlobalPlanner
from expertnav.core.worlds import generate_building, rasterize
from expertnav.experiments.evaluate.buildings import (SUITE_FILE, SUITE_SIZE, evaluate_buildings, rates, suite_records,
                                                      suite_task, task_record, wilson)


@pytest.fixture(scope="module")
def bundled():
    return json.loads(SUITE_FILE.read_text())["tasks"]


def test_bundled_file_holds_the_whole_suite_on_held_out_floors(bundled):
    assert len(bundled) == SUITE_SIZE
    assert [t["floor"] for t in bundled] == list(range(SUITE_SIZE))
    assert all(t["seed"] == EVAL_FLOOR_SEED0 + t["floor"] for t in bundled)
    counts = Counter(t["category"] for t in bundled)
    assert set(counts) <= set(CATEGORIES)
    # the rule asks for each category on a fifth of the floors; a floor lacking one gets another
    assert all(counts[c] >= SUITE_SIZE // len(CATEGORIES) // 2 for c in CATEGORIES), counts


@pytest.mark.parametrize("index", [1, 4])
def test_bundled_tasks_are_what_the_rule_draws(bundled, index):
    assert task_record(suite_task(index)) == bundled[index]


def test_bundled_tasks_are_solvable_and_within_the_rules(bundled):
    for rec in bundled[:3]:
        world = generate_building(rec["seed"])
        path = GlobalPlanner(rasterize(world)).plan(rec["start"][:2], rec["goal"])
        d = np.hypot(*np.subtract(rec["goal"], rec["start"][:2]))
        assert 1.5 <= d <= 6.0
        assert np.allclose(path[0], rec["start"][:2], atol=0.1) and np.allclose(path[-1], rec["goal"], atol=0.1)


def test_records_past_the_file_are_drawn_by_the_rule(tmp_path):
    short = tmp_path / "suite.json"
    short.write_text(json.dumps({"tasks": [task_record(suite_task(0))]}))
    recs = suite_records(2, path=short)
    assert recs[0]["floor"] == 0 and recs[1] == task_record(suite_task(1))


def test_wilson_interval_and_rates():
    assert wilson(0, 0) == (None, None)
    lo, hi = wilson(5, 10)
    assert lo < 0.5 < hi and 0 < lo and hi < 1
    assert wilson(10, 10)[1] == pytest.approx(1.0)
    r = rates(["goal", "goal", "collision", "timeout"])
    assert (r["episodes"], r["success"], r["collision"], r["timeout"]) == (4, 0.5, 0.25, 0.25)


def test_evaluation_counts_every_episode_once(tmp_path):
    res = evaluate_buildings(go_to_goal, n=3, out_dir=tmp_path)
    assert res["episodes"] == 3 and res["floor_seeds"] == [EVAL_FLOOR_SEED0, EVAL_FLOOR_SEED0 + 2]
    assert sum(c["episodes"] for c in res["by_category"].values()) == 3
    ends = [e["end"] for e in res["episodes_detail"]]
    assert res["success"] == ends.count("goal") / 3 and res["collision"] == ends.count("collision") / 3
    assert res["success"] + res["collision"] + res["timeout"] == pytest.approx(1.0)
    on_disk = json.loads((tmp_path / "buildings.json").read_text())
    assert on_disk["by_category"] == res["by_category"]
    assert (tmp_path / "buildings.png").stat().st_size > 0


def test_evaluation_refuses_a_bad_size():
    with pytest.raises(ValueError, match="whole number"):
        evaluate_buildings(go_to_goal, n=0)


def test_the_planned_suite_drives_the_same_tasks_along_the_plan(tmp_path):
    """buildings_planned: the same floors and tasks, the policy handed waypoints along the global
    plan; a go-to-goal controller, which collides or stalls at corners given the goal alone, then
    reaches the goals as a path tracker does."""
    alone = evaluate_buildings(go_to_goal, n=5, figure=False)
    planned = evaluate_buildings(go_to_goal, n=5, out_dir=tmp_path, planned=True)
    assert planned["suite"] == "buildings_planned" and alone["suite"] == "buildings"
    key = lambda e: (e["seed"], e["category"], tuple(e["start"]), tuple(e["goal"]))  # noqa: E731
    assert [key(e) for e in planned["episodes_detail"]] == [key(e) for e in alone["episodes_detail"]]
    assert planned["success"] >= 0.8 and planned["success"] > alone["success"]
    assert all(e["steps"] <= 500 for e in planned["episodes_detail"])
    assert (tmp_path / "buildings_planned.json").is_file() and (tmp_path / "buildings_planned.png").stat().st_size > 0
    assert not (tmp_path / "buildings.json").exists()
