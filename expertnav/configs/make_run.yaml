# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) with the shared recipe (recipe.yaml: the same exploration and curriculum schedules)
# on a budget of about 20 minutes of one 2-core laptop CPU: 300k env steps, ~70k updates.
# Measured over 3 seeds (README): 81 / 89 / 76% success on the evaluation pairs (mean 82%), 2 / 5 /
# 10% collisions; 14.5 min for the whole `make run` on 2 shared cores of the earlier machine, 23-25 min on
# the slower 2.0 GHz VMs of sessions 4-5 (README). With the paper's one-step TD
# targets (buffer.n_step 1, earlier update code): 68 / 55 / 57% (mean 60%).
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train: {steps: 300000}
