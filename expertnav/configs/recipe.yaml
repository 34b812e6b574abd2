# The training recipe shared by every method of the comparison (the methods differ only in
# reward, buffer and algorithm). The paper's values (batch 40 + 2 or 42, r_g 100, r_c -100,
# 500-step episodes) and the reading's where it gives none (TD3 0.2 / 0.5 / 2, tau 0.005, gamma
# 0.99; docs/paper.md, "Replay buffers and training") are the config defaults; the departures
# below were measured (docs/paper.md, "Training recipe"): 16 envs at 0.25 updates per env
# step, Adam 1e-4 (actor) / 3e-4 (critic), a go-to-goal warm-up, a goal-distance curriculum,
# decaying exploration noise, 5-step TD targets.
# About 195k updates: 34-45 minutes on a 2-core VM (3 seeds, docs/results.md).
env: {world: training_arena, num_envs: 16}
agent: {algo: td3, actor_lr: 0.0001, critic_lr: 0.0003}
buffer: {n_step: 5}
train:
  steps: 800000
  warmup_steps: 20000
  warmup_policy: go_to_goal
  updates_per_step: 0.25
  expl_noise_start: 0.5
  expl_noise_end: 0.1
  expl_noise_decay_steps: 240000
  curriculum_steps: 160000
  curriculum_start: [1.0, 2.5]
  log_every: 8000
  eval_every: 40000
  checkpoint_every: 40000
