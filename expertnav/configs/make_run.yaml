# The training that `make run` does: ours w/ buffer (expert-feature reward, TD3, batch = 40 from H
# + 2 from E) on a budget of about 20 minutes of one 2-core laptop CPU (~70k updates).
# Departures from the paper's defaults, each measured (README, "Differences from the paper"):
# 16 envs with 0.25 updates per env step, Adam 3e-4, a go-to-goal warm-up, a goal-distance
# curriculum and a decaying exploration noise.
env: {world: training_arena, num_envs: 16}
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
agent: {algo: td3, actor_lr: 0.0003, critic_lr: 0.0003}
buffer: {h_batch: 40, e_batch: 2, demos: runs/demos}
train:
  steps: 300000
  warmup_steps: 20000
  warmup_policy: go_to_goal
  updates_per_step: 0.25
  expl_noise_start: 0.5
  expl_noise_end: 0.1
  expl_noise_decay_steps: 120000
  curriculum_steps: 100000
  curriculum_start: [1.0, 2.5]
  log_every: 8000
  eval_every: 40000
  checkpoint_every: 40000
