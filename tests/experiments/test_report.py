"""The Markdown reports, on a hand-made comparison folder (no training)."""

import json

import yaml

from expertnav.experiments.report import write_main_report, write_report

T4 = {"v_delta_mean": 0.1, "v_delta_sd": 0.2, "w_delta_mean": 0.3, "w_delta_sd": 0.4, "mae_v": 0.5, "mae_w": 0.6,
      "mae_abs_w": 0.7}
POLICY = {"episodes": 10, "step_delta_mean": -40.0, "step_delta_sd": 10.0, "step_delta_success_mean": 12.5,
          "r_ep_mean": 5.0, "r_ep_sd": 1.0, "v_mean": 0.7, "v_sd": 0.1, "abs_w_mean": 0.4, "abs_w_sd": 0.2,
          "l2_mean": 3.0, "l2_sd": 1.0, "l2_success_mean": 8.25, "l2_total": 30.0, "success": 0.2, "collision": 0.8,
          "timeout": 0.0}
EXPERT = {"episodes": 10, "steps_mean": 60.0, "steps_sd": 5.0, "r_ep_mean": 91.5, "r_ep_sd": 3.0, "v_mean": 0.61,
          "v_sd": 0.3, "abs_w_mean": 0.44, "abs_w_sd": 0.33}


def _run(run, eval_episodes, policy=POLICY, t4=T4, q=(1, 2, 3, 4), success=0.2):
    (run / "eval").mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump({"train": {"eval_episodes": eval_episodes}}))
    (run / "done.json").write_text(json.dumps({"step": 3000, "updates": 3000, "wall": 60.0,
                                               "final_eval": {"success": success, "collision": 1 - success,
                                                              "timeout": 0.0}}))
    (run / "eval" / "table4.json").write_text(json.dumps(t4))
    (run / "eval" / "table5.json").write_text(json.dumps({"policy": policy, "expert": EXPERT}))
    recs = [{"kind": "train", "step": 500 * k, "updates": 500 * k, "wall": 10.0 * k, "q_mean": v, "q_max": 2 * v}
            for k, v in enumerate(q, start=1)]
    recs.append({"kind": "eval", "step": 2000, "updates": 2000, "wall": 40.0, "success": 0.2, "collision": 0.8,
                 "timeout": 0.0})
    (run / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    return run


def _demos(d):
    c = {k: 0.5 for k in ("o_v", "o_w", "phi_v", "phi_w")}
    d.mkdir(parents=True)
    (d / "coefficients.yaml").write_text(yaml.safe_dump({"ratio_mean": c, "least_squares": c, "samples": 600,
                                                         "files": 10}))
    return d


def _row(text, name):
    return next(line for line in text.splitlines() if line.startswith(f"| {name} |")).split(" | ")


def test_comparison_report_states_its_pairs_and_the_experts_column(tmp_path):
    out = tmp_path / "cmp"
    _run(out / "runs" / "ours_w_buffer" / "seed_0", 20)
    _run(out / "runs" / "hc_w_obs" / "seed_0", 20)
    text = write_report(out, ["ours_w_buffer", "hc_w_obs"], 1, _demos(out / "demos")).read_text()
    assert "20 fixed start/goal pairs" in text and "100 fixed" not in text
    t5 = text[text.index("## Table 5"):text.index("## Figures")]
    header = next(line for line in t5.splitlines() if line.startswith("| metric |"))
    assert header.rstrip(" |").endswith("Expert (ours)")
    assert _row(t5, "Mean v")[-1].startswith("0.61 (paper 0.59)")
    assert _row(t5, "Mean r_ep")[-1].startswith("91.50")
    assert _row(t5, "Mean step_delta")[-1].startswith("-")  # not a number the expert has
    succ = _row(t5, "Mean step_delta, successes only")
    assert succ[1] == "12.50 (n=1)" and succ[2] == "12.50 (n=1)"  # one seed: no interval
    assert _row(t5, "Mean L2, successes only")[1] == "8.25 (n=1)"


def test_comparison_report_names_differing_pair_counts(tmp_path):
    out = tmp_path / "cmp"
    _run(out / "runs" / "ours_w_buffer" / "seed_0", 20)
    _run(out / "runs" / "hc_w_obs" / "seed_0", 100)
    text = write_report(out, ["ours_w_buffer", "hc_w_obs"], 1, _demos(out / "demos")).read_text()
    assert "20/100 fixed start/goal pairs" in text


def test_main_report_has_the_experts_column_and_successes_only_rows(tmp_path):
    out = tmp_path / "main"
    run = _run(out / "ours_w_buffer", 20, policy={**POLICY, "l2_success_mean": None})  # no success: None
    base = {"success": 0.4, "collision": 0.6, "timeout": 0.0, "episodes": 20}
    text = write_main_report(out, run, _demos(out / "demos"), base, wall=120.0).read_text()
    t5 = text[text.index("## Table 5"):]
    assert "| metric | ours | expert (ours) | paper (ours w/ buffer) | paper (expert) |" in t5
    assert _row(t5, "Mean v")[1:] == ["0.700", "0.610", "0.78", "0.59 |"]
    assert _row(t5, "Mean step_delta, successes only")[1] == "12.500"
    assert _row(t5, "Mean L2, successes only")[1] == "-"
    assert "20 fixed random start/goal pairs" in text


def test_main_report_says_which_targets_the_run_meets(tmp_path):
    out = tmp_path / "main"
    run = _run(out / "ours_w_buffer", 20)
    done = json.loads((run / "done.json").read_text())
    done.update(train_wall=540.0, final_eval={"success": 0.92, "collision": 0.04, "timeout": 0.04})
    (run / "done.json").write_text(json.dumps(done))
    base = {"success": 0.4, "collision": 0.6, "timeout": 0.0, "episodes": 20}
    text = write_main_report(out, run, _demos(out / "demos"), base, wall=16.5 * 60).read_text()
    assert _row(text, "success")[1:] == [">= 90%", "92%", "met |"]
    assert _row(text, "collision")[1:] == ["<= 3%", "4%", "**not met** |"]
    assert _row(text, "training time")[1:] == ["<= 10 min", "9.0 min", "met |"]
    assert _row(text, "whole job")[1:] == ["<= 15 min", "16.5 min", "**not met** |"]



def test_the_nonlinear_method_has_no_paper_numbers(tmp_path):
    out = tmp_path / "cmp"
    _run(out / "runs" / "ours_w_buffer" / "seed_0", 20)
    _run(out / "runs" / "ours_nonlinear" / "seed_0", 20)
    text = write_report(out, ["ours_w_buffer", "ours_nonlinear"], 1, _demos(out / "demos")).read_text()
    t4 = text[text.index("## Table 4"):text.index("## Table 5")]
    header = next(line for line in t4.splitlines() if line.startswith("| metric |"))
    assert header.split(" | ")[1:3] == ["Ours w/ buffer", "Ours non-linear w/ buffer |"]
    ours, nonlinear = _row(t4, "Mean v_delta")[1:3]
    assert ours == "0.10 (n=1) (paper 0.20)" and nonlinear.rstrip(" |") == "0.10 (n=1)"
    t5 = text[text.index("## Table 5"):text.index("## Figures")]
    assert "(paper" in _row(t5, "Mean r_ep")[1] and "(paper" not in _row(t5, "Mean r_ep")[2]
    assert "## Non-linear expert features" not in text  # no model was fitted in this folder


def _seeds(out, method, l2, v_delta, flat_from, success):
    """Three seeds of ``method``: table5 l2_mean, table4 v_delta_mean and success per seed, mean Q
    flat (at 10) from record ``flat_from[s]`` of 20 records 500 steps apart."""
    for s in range(3):
        q = [10.0 * min(1.0, k / flat_from[s]) for k in range(1, 21)]
        _run(out / "runs" / method / f"seed_{s}", 20, policy={**POLICY, "l2_mean": l2[s]},
             t4={**T4, "v_delta_mean": v_delta[s]}, q=q, success=success[s])


def test_comparison_report_gives_intervals_q_saturation_and_the_claims_verdicts(tmp_path):
    out = tmp_path / "cmp"
    _seeds(out, "ours_w_buffer", l2=[3.0, 3.1, 2.9], v_delta=[0.05, -0.06, 0.04], flat_from=[4, 4, 6],
           success=[0.5, 0.6, 0.7])
    _seeds(out, "ours_wo_buffer", l2=[3.0, 5.0, 7.0], v_delta=[0.3, 0.31, 0.29], flat_from=[8, 9, 10],
           success=[0.5, 0.5, 0.5])
    _seeds(out, "hc_w_obs", l2=[6.0, 6.2, 5.8], v_delta=[0.01, -0.01, 0.0], flat_from=[12, 12, 12],
           success=[0.1, 0.2, 0.3])
    cmd = "expertnav reproduce --out cmp --seeds 3 --budget 10000"
    (out / "command.txt").write_text(cmd + "\n")
    text = write_report(out, ["ours_w_buffer", "ours_wo_buffer", "hc_w_obs"], 3, _demos(out / "demos")).read_text()
    assert f"```\n{cmd}\n```" in text.split("\n## ")[0]  # at the top, in a code block
    # success: mean 0.6, S.D. 0.1, t_{0.975,2} 0.1 / sqrt(3) = 0.2484; H.C.'s 0.2 - 0.2484 clipped at 0
    assert _row(text, "Ours w/ buffer")[1] == "0.60 [0.35, 0.85]"
    assert _row(text, "H.C. w/ obs.")[1] == "0.20 [0.00, 0.45]"
    t5 = text[text.index("## Table 5"):text.index("## Q saturation")]
    assert _row(t5, "Mean L2")[1] == "3.00 [2.75, 3.25] (paper 34.60)"
    q = text[text.index("## Q saturation"):text.index("## Figures")]
    assert "within 5% of its final plateau" in q and "last 10%" in q
    # flat from record 4 (step 2000, wall 40 s) in two seeds, 6 (3000, 60 s) in the third
    assert _row(q, "Ours w/ buffer")[1:5] == ["2333 [899, 3768]", "0: 2000, 1: 2000, 2: 3000", "47 [18, 75]",
                                             "0: 40, 1: 40, 2: 60 |"]
    claims = text[text.index("## The paper's claims"):text.index("## Expert feature coefficients")]
    lines = [line for line in claims.splitlines() if line.startswith("- **(")]
    assert len(lines) == 10  # (a) x 2, (b) x 4, (c) x 4
    a_w, a_wo = lines[0], lines[1]
    assert "Ours w/ buffer drives closest" in a_w and "**holds**" in a_w and "closest competitor H.C. w/ obs." in a_w
    assert "Ours w/ buffer 3.00 vs H.C. w/ obs. 6.00: difference -3.00" in a_w and "Welch p = " in a_w
    assert "Paper: Ours w/ buffer 34.60, lowest other H.C. w/ obs. 34.96." in a_w
    assert "**inconclusive**" in a_wo and "not resolved" in a_wo  # 5 +- 2 against 6.0 +- 0.2
    v_w = lines[2]
    assert "|mean v_delta|" in v_w and "**does not hold**" in v_w and "H.C. w/ obs. is significantly lower" in v_w
    steps_all, steps_pair = lines[6], lines[7]
    assert "saturates first (env steps)" in steps_all and "**holds**" in steps_all
    assert "before Ours w/o buffer's (env steps)" in steps_pair and "**holds**" in steps_pair
    assert "Rule: for a claim" in claims and "Welch's t-test" in claims


def test_with_one_seed_every_claim_is_inconclusive(tmp_path):
    out = tmp_path / "cmp"
    _run(out / "runs" / "ours_w_buffer" / "seed_0", 20)
    _run(out / "runs" / "hc_w_obs" / "seed_0", 20, policy={**POLICY, "l2_mean": 9.0})
    text = write_report(out, ["ours_w_buffer", "hc_w_obs"], 1, _demos(out / "demos")).read_text()
    claims = text[text.index("## The paper's claims"):text.index("## Expert feature coefficients")]
    lines = [line for line in claims.splitlines() if line.startswith("- **(")]
    ran = [line for line in lines if "Ours w/o buffer" not in line]  # ours w/o buffer did not run
    assert ran and all("**inconclusive (n < 2)**" in line for line in ran)
    assert "Command line: not recorded" in text  # no command.txt in a hand-made folder
