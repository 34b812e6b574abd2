# DDPG variant of: Ours non-linear w/ buffer (not in the paper), batch = 40 from H + 2 from E.
# The model comes from `expertnav fit DIR --model nonlinear --out DIR/nonlinear.yaml`
# (`expertnav reproduce` fits it beside the coefficients).
base: recipe.yaml
reward: {name: expert_nonlinear, model: runs/demos/nonlinear.yaml}
agent: {algo: ddpg}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
