"""The paper's own numbers (Tables 3-5), printed beside ours in reports."""

from expertnav.core.constants import PAPER_COEFFICIENTS

#: method key -> (label in the paper's tables, config file under expertnav/configs/)
METHODS = {
    "ours_wo_buffer": ("Ours w/o buffer", "ours_wo_buffer.yaml"),
    "ours_w_buffer": ("Ours w/ buffer", "ours_w_buffer.yaml"),
    "hc_wo_obs": ("H.C. w/o obs.", "hc_wo_obs.yaml"),
    "hc_w_obs": ("H.C. w/ obs.", "hc_w_obs.yaml"),
    "r1": ("r1 (candidate)", "r1.yaml"),
    "r2": ("r2 (candidate)", "r2.yaml"),
    "ours_nonlinear": ("Ours non-linear w/ buffer", "ours_nonlinear.yaml"),  # not in the paper (its section 7)
}
DDPG_METHODS = {f"ddpg_{k}": (f"DDPG {label}", f"ddpg_{cfg}") for k, (label, cfg) in METHODS.items()}

TABLE3 = dict(PAPER_COEFFICIENTS)

#: Table 4: mean / S.D. of v_delta and w_delta
TABLE4 = {
    "ours_wo_buffer": {"v_delta_mean": 0.17, "v_delta_sd": 0.32, "w_delta_mean": 0.29, "w_delta_sd": 0.36},
    "ours_w_buffer": {"v_delta_mean": 0.20, "v_delta_sd": 0.32, "w_delta_mean": 0.23, "w_delta_sd": 0.36},
    "hc_wo_obs": {"v_delta_mean": 0.13, "v_delta_sd": 0.33, "w_delta_mean": 0.18, "w_delta_sd": 0.36},
    "hc_w_obs": {"v_delta_mean": 0.12, "v_delta_sd": 0.35, "w_delta_mean": 0.19, "w_delta_sd": 0.36},
    "r1": {"v_delta_mean": 0.02, "v_delta_sd": 0.42, "w_delta_mean": 0.37, "w_delta_sd": 0.35},
    "r2": {"v_delta_mean": -0.14, "v_delta_sd": 0.49, "w_delta_mean": 0.43, "w_delta_sd": 0.34},
}

#: Table 5: trajectory level (Expert column: mean v 0.59 (0.31), mean |w| 0.52 (0.32))
TABLE5 = {
    "ours_wo_buffer": {"step_delta_mean": -2.34, "step_delta_sd": 27.03, "r_ep_mean": 67.96, "r_ep_sd": 44.22,
                       "v_mean": 0.76, "v_sd": 0.36, "w_mean": 0.69, "w_sd": 0.34, "l2_mean": 35.60,
                       "l2_sd": 47.06, "l2_total": 5696.70},
    "ours_w_buffer": {"step_delta_mean": -4.04, "step_delta_sd": 26.69, "r_ep_mean": 65.64, "r_ep_sd": 51.41,
                      "v_mean": 0.78, "v_sd": 0.35, "w_mean": 0.65, "w_sd": 0.35, "l2_mean": 34.60,
                      "l2_sd": 48.31, "l2_total": 5536.64},
    "hc_wo_obs": {"step_delta_mean": 8.78, "step_delta_sd": 65.30, "r_ep_mean": 49.79, "r_ep_sd": 149.26,
                  "v_mean": 0.61, "v_sd": 0.42, "w_mean": 0.58, "w_sd": 0.37, "l2_mean": 48.92, "l2_sd": 97.01,
                  "l2_total": 7826.77},
    "hc_w_obs": {"step_delta_mean": 4.71, "step_delta_sd": 67.86, "r_ep_mean": 56.15, "r_ep_sd": 155.51,
                 "v_mean": 0.60, "v_sd": 0.46, "w_mean": 0.56, "w_sd": 0.37, "l2_mean": 34.96, "l2_sd": 48.73,
                 "l2_total": 5593.84},
    "r1": {"step_delta_mean": 4.03, "step_delta_sd": 54.94, "r_ep_mean": 65.85, "r_ep_sd": 80.91, "v_mean": 0.55,
           "v_sd": 0.46, "w_mean": 0.78, "w_sd": 0.33, "l2_mean": 39.45, "l2_sd": 125.59, "l2_total": 6312.74},
    "r2": {"step_delta_mean": 77.36, "step_delta_sd": 137.99, "r_ep_mean": 4.33, "r_ep_sd": 224.71,
           "v_mean": 0.22, "v_sd": 0.39, "w_mean": 0.92, "w_sd": 0.22, "l2_mean": 64.38, "l2_sd": 133.20,
           "l2_total": 10301.18},
    "expert": {"v_mean": 0.59, "v_sd": 0.31, "w_mean": 0.52, "w_sd": 0.32},
}
