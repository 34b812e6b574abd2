# H.C. w/ obs (eqs 21-22): r = v - |w| - r_obs, TD3, batch = 42 from H.
base: recipe.yaml
reward: {name: hc_obs}
agent: {algo: td3}
buffer: {h_batch: 42, e_batch: 0}
