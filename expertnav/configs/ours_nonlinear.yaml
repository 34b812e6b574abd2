# Ours non-linear w/ buffer (not in the paper: its section 7's future work, docs/paper.md, "Non-linear
# expert features"): the expert-feature reward of eqs 10-14 around an MLP's expected (v, w) of
# (l_min, theta) instead of the linear models of eqs 2-9; otherwise Ours w/ buffer (TD3, 40 from H + 2 from E).
# The model comes from `expertnav fit DIR --model nonlinear --out DIR/nonlinear.yaml`
# (`expertnav reproduce` fits it beside the coefficients).
base: recipe.yaml
reward: {name: expert_nonlinear, model: runs/demos/nonlinear.yaml}
agent: {algo: td3}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
