# Ours w/ buffer (the paper's method): expert-feature reward, TD3, batch = 40 from H + 2 from E.
# Coefficients and demonstrations come from `expertnav demos collect` + `expertnav fit`
# (`make run` / `expertnav reproduce` produce both under their output folder).
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
agent: {algo: td3}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
