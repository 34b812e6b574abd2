# r1 (CANDIDATE for the paper's ref [38]): heading alignment, TD3, batch = 42 from H.
# The candidate is documented in docs/paper.md, "Baseline rewards".
base: recipe.yaml
reward: {name: r1}
agent: {algo: td3}
buffer: {h_batch: 42, e_batch: 0}
