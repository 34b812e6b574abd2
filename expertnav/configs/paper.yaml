# The paper's training recipe, as docs/paper.md reads it, for `expertnav reproduce --recipe paper`
# (in place of recipe.yaml under every method's config): one robot and one update per env step,
# the networks of Tables 1-2, batch 40 from H + 2 from E (or 42 from H: the method configs set it),
# one-step TD targets, TD3's usual values where the paper gives none (Adam 1e-3 for both networks,
# smoothing 0.2 clipped at 0.5, policy delay 2, tau 0.005, gamma 0.99), uniform random warm-up
# actions and no goal-distance curriculum. The exploration noise decays (the paper gives no values;
# these are the config's defaults). The budget, evaluations and checkpoints are recipe.yaml's, so the
# two recipes are compared on the same env steps (here also 800k updates: ~4x recipe.yaml's).
env: {world: training_arena, num_envs: 1}
agent: {algo: td3, network: paper, actor_lr: 0.001, critic_lr: 0.001, discount: 0.99, tau: 0.005,
        policy_noise: 0.2, noise_clip: 0.5, policy_delay: 2}
buffer: {n_step: 1, h_batch: 40, e_batch: 2}
train:
  steps: 800000
  warmup_steps: 2000
  warmup_policy: random
  updates_per_step: 1.0
  expl_noise_start: 0.5
  expl_noise_end: 0.1
  expl_noise_decay_steps: 100000
  curriculum_steps: 0
  log_every: 8000
  eval_every: 40000
  checkpoint_every: 40000
