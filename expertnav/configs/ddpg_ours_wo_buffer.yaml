# DDPG variant of: Ours w/o buffer: expert-feature reward, batch = 42 from H.
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
agent: {algo: ddpg}
buffer: {h_batch: 42, e_batch: 0}
