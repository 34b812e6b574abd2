# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) with the shared recipe (recipe.yaml: the same exploration and curriculum schedules)
# on a budget of about 20 minutes of one 2-core laptop CPU: 300k env steps, ~70k updates.
# Measured over 3 seeds (README): 52 / 45 / 62% success on the evaluation pairs. Schedules
# shortened to the budget (sigma over 120k steps, curriculum over 100k) gave 61 / 47 / 67%:
# the same within the spread of seeds.
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train: {steps: 300000}
