# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) with the shared recipe (recipe.yaml: the same exploration and curriculum schedules)
# on a budget of about 20 minutes of one 2-core laptop CPU: 300k env steps, ~70k updates.
# Measured over 3 seeds (README): 68 / 55 / 57% success on the evaluation pairs (mean 60%);
# with the actor's Adam at 3e-4 instead of 1e-4: 52 / 45 / 62% (mean 53%).
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train: {steps: 300000}
