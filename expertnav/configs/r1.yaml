# r1 (CANDIDATE for the paper's ref [38], see SPEC): heading alignment, TD3, batch = 42 from H.
base: recipe.yaml
reward: {name: r1}
agent: {algo: td3}
buffer: {h_batch: 42, e_batch: 0}
