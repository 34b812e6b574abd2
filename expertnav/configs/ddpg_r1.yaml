# DDPG variant of: r1 (CANDIDATE for the paper's ref [38], see SPEC): heading alignment, batch = 42 from H.
base: recipe.yaml
reward: {name: r1}
agent: {algo: ddpg}
buffer: {h_batch: 42, e_batch: 0}
