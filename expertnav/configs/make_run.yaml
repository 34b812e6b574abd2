# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) with the shared recipe (recipe.yaml: the same exploration and curriculum schedules)
# on a budget that fits 20 minutes of a 2-core 2.0 GHz VM (README): 240k env steps, 55k updates,
# 16.5 min of training there (the whole make run from a fresh clone: 19 min 43 s). No schedule
# depends on train.steps, so these are the first 240k steps of the 800k-step default run. Over 3
# seeds: 77 / 77 / 67% success (README, "What it reached"). The earlier 300k budget (70k updates,
# 81 / 89 / 76%) took 20 min of training on that VM (23 min 14 s for the whole make run).
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train: {steps: 240000}
