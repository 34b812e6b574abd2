"""Evaluation of a policy against expert demonstrations: Tables 4-5, Figures 4-5, generalization.

``evaluate_run(RUN_DIR, demos)`` loads ``RUN_DIR/checkpoints/latest.pt`` and calls
:func:`evaluate_policy`, which writes into ``RUN_DIR/eval/`` (or any ``out_dir``)::

    table4.json            action level (paper Table 4)
    table5.json            trajectory level (paper Table 5), per file and aggregated, + the expert's row
    scenarios.json         the scenarios/ worlds: policy vs the scripted expert (Figure 5)
    generalization.json    success / collision / timeout on random pairs in an unseen world
    summary.json           everything above without the per-file lists (what the functions return)
    trajectories.npz       policy and expert positions of every Table 5 episode (for replotting)
    fig4_trajectories.png  policy over expert paths on the map, a grid of examples (Figure 4)
    fig5_scenarios.png     policy (and scripted expert) on every scenario world (Figure 5)

The folder is written as a whole (:func:`expertnav.core.fileio.atomic_dir`): computed in a temp folder
beside it (``eval.tmp-XXXX``) that replaces it at the end, ``summary.json`` last, so it holds one
evaluation or none; temp folders of killed runs are removed by the next evaluation, and a folder
holding other files is refused rather than replaced.

Definitions (docs/paper.md, "Evaluation"). Executed units: v = (a0 + 1) / 2 m/s, w = a1 rad/s
(the actor output clipped to [-1, 1] first, as the simulator clips the command).

Table 4: the deterministic policy is run on the observation of every expert sample (all files
pooled); v_delta = v_policy - v_expert, w_delta = |w_policy| - |w_expert|. Reported: mean and S.D.
of each, the mean absolute errors ``mae_v`` = mean |v_policy - v_expert|, ``mae_w`` = mean
|w_policy - w_expert| (signed w, so turning the wrong way counts) and ``mae_abs_w`` = mean |w_delta|,
and the sample count.

Table 5: every file whose world can be loaded is replayed from its start pose and goal in
``load_world(demo.world).with_obstacles(demo.layout_obstacles())``; files with the same world
and layout share one :class:`~expertnav.core.sim.BatchSim` (one env per file). The other files (a typo,
a rosbag's world 'real') are left out of both columns and listed under ``skipped`` (the summary
names them); none left is a ValueError before anything is computed. An episode ends at the
goal, a collision or 500 steps. Per episode: ``step_delta`` = steps_policy - steps_expert (steps
= commands executed; the expert's = its number of samples), ``r_ep`` = sum of the eq-18 rewards
of its transitions with the expert-feature immediate reward (``coefficients``: a mapping or a
coefficients file; :func:`evaluate_run` defaults to the checkpoint's, or Table 3 when it has none;
``coefficients_source`` says which), mean v and mean |w| of the executed commands, ``l2`` = sum over the
policy positions (start included) of the distance to the nearest expert position (the samples'
poses plus the pose the last command reached, ``meta["final"]``). Aggregates: mean and S.D. over
episodes (``l2_total`` the sum), v and |w| mean and S.D. pooled over all steps of all episodes
(as the Expert column of the paper, whose S.D. is over samples), and the end rates, which sum to
1. Every S.D. is the population one (ddof = 0). The paper does not say how failed episodes enter
step_delta; here every episode does, and ``step_delta_success_mean`` / ``_sd`` and
``l2_success_mean`` / ``_sd`` are over successes only (None without one): an early crash scores a
small step_delta and L2.

Generalization: :func:`expertnav.core.rollout.rollout_pairs` on ``episodes`` random start/goal pairs
(fixed seed :data:`GENERALIZATION_SEED`, the world's own spawn distances) in a world the policy
did not train in: 'expert_hall' unless it trained there, else 'training_arena'.

Modules: :mod:`~expertnav.experiments.evaluate.common` (policy callables, helpers), :mod:`~.rollouts`,
:mod:`~.tables` (Tables 4-5), :mod:`~.scenarios` (Figure 5's worlds, generalization),
:mod:`~.plots` (Figures 4-5) and :mod:`~.run` (:func:`evaluate_policy`, :func:`evaluate_run`).
"""

from expertnav.experiments.evaluate.common import (END_NAMES, GENERALIZATION_SEED, PolicyFn, as_policy, expert_positions,
                                       l2_to_path, load_policy)
from expertnav.experiments.evaluate.plots import pick_examples, plot_fig4, plot_fig5
from expertnav.experiments.evaluate.rollouts import rollout_demos, rollout_fixed
from expertnav.experiments.evaluate.run import evaluate_policy, evaluate_run, format_summary
from expertnav.experiments.evaluate.scenarios import (default_generalization_world, evaluate_scenarios, generalization,
                                          scripted_expert_path)
from expertnav.experiments.evaluate.tables import aggregate_episodes, expert_returns, expert_row, table4, table5

__all__ = [
    "END_NAMES", "GENERALIZATION_SEED", "PolicyFn", "aggregate_episodes", "as_policy", "default_generalization_world",
    "evaluate_policy", "evaluate_run", "evaluate_scenarios", "expert_positions", "expert_returns", "expert_row",
    "format_summary", "generalization", "l2_to_path", "load_policy", "pick_examples", "plot_fig4", "plot_fig5",
    "rollout_demos", "rollout_fixed", "scripted_expert_path", "table4", "table5",
]
