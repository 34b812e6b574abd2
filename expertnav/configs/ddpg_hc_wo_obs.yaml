# DDPG variant of: H.C. w/o obs (eq 20): r = v - |w|, batch = 42 from H.
base: recipe.yaml
reward: {name: hc}
agent: {algo: ddpg}
buffer: {h_batch: 42, e_batch: 0}
