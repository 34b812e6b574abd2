# DDPG variant of: r1 (CANDIDATE for the paper's ref [38]): heading alignment, batch = 42 from H.
# The candidate is documented in docs/paper.md, "Baseline rewards".
base: recipe.yaml
reward: {name: r1}
agent: {algo: ddpg}
buffer: {h_batch: 42, e_batch: 0}
