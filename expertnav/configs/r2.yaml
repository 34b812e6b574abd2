# r2 (CANDIDATE for the paper's ref [39]): progress to the goal, TD3, batch = 42 from H.
# The candidate is documented in docs/paper.md, "Baseline rewards".
base: recipe.yaml
reward: {name: r2}
agent: {algo: td3}
buffer: {h_batch: 42, e_batch: 0}
