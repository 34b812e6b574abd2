# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) with the shared recipe on a budget of about 20 minutes of one 2-core laptop CPU
# (~70k updates): the schedules are shortened to the budget.
base: recipe.yaml
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train:
  steps: 300000
  expl_noise_decay_steps: 120000
  curriculum_steps: 100000
