# Ours w/o buffer: expert-feature reward, TD3, batch = 42 from H.
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
agent: {algo: td3}
buffer: {h_batch: 42, e_batch: 0}
