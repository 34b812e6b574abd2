# H.C. w/o obs (eq 20): r = v - |w|, TD3, batch = 42 from H.
base: recipe.yaml
reward: {name: hc}
agent: {algo: td3}
buffer: {h_batch: 42, e_batch: 0}
