# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) with the shared recipe (recipe.yaml: the same exploration and curriculum schedules)
# on a budget of about 20 minutes of one 2-core laptop CPU: 300k env steps, ~70k updates.
# (Shortening the schedules to the budget - sigma over 120k steps, curriculum over 100k - was
# measured worse: one of three seeds stood still, 0% success.)
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train: {steps: 300000}
