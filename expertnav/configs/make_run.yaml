# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) with the shared recipe (recipe.yaml: the same exploration and curriculum schedules)
# on a budget chosen to fit make run in 20 minutes on a 2-core VM: 240k env steps, 55k updates
# (8-11 min of training on an AMD EPYC, 14-16.5 min on a 2.0 GHz Xeon). No schedule depends on
# train.steps, so these are the first 240k steps of the 800k-step default run (ours_w_buffer.yaml).
# Over 3 seeds: 77.7% mean success on the AMD EPYC (docs/results.md). 300k steps reached more
# (82% on the Xeon) but took 20 min of training alone there.
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train: {steps: 240000}
