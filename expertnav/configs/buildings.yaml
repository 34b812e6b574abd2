# Ours w/ buffer (the paper's method) trained on generated building floors and the arena at once,
# for the held-out buildings suite (`expertnav evaluate RUN --demos DIR --suite buildings`).
# Everything not set here is the comparison's recipe (recipe.yaml), so a run differs from
# ours_w_buffer.yaml only in its worlds and its expert buffer.
# Needs, besides runs/demos (the hall demos and their coefficients, as ours_w_buffer.yaml):
#   expertnav demos collect --world generated --n 160 --out runs/demos_buildings
base: recipe.yaml
env:
  # 16 envs stepped together, as the recipe: half keep the arena the method is tuned on (and whose
  # fixed pairs the learning curve uses), half meet doorways, corridors and furniture, a new
  # 30 m x 30 m floor per reset, the suite's kind of floor (floor seeds below EVAL_FLOOR_SEED0,
  # so never one of its held-out floors)
  num_envs: 16
  worlds: {training_arena: 8, generated: 8}
  # the world of the periodic evaluation (the trainer's fixed pairs): the arena, so the curve is
  # comparable with ours_w_buffer's; the suite judges the floors after training
  world: training_arena
  # one start-goal range for both worlds (the curriculum widens it to this): the arena's own and
  # the suite's straight-line range, 1.5-6 m
  goal_distance: [1.5, 6.0]
# the paper's reward (eqs 10-14, 18) with the coefficients fitted on the hall demos, as in
# ours_w_buffer.yaml: the expert's style is the same wherever it drives
reward: {name: expert, coefficients: runs/demos/coefficients.yaml}
# TD3, as ours_w_buffer.yaml
agent: {algo: td3}
buffer:
  # the paper's batch: 40 from H and 2 from E
  h_batch: 40
  e_batch: 2
  # E from the scripted expert on generated floors: its transitions pass doorways and corridor
  # corners, the parts of a floor the arena lacks
  demos: runs/demos_buildings
train:
  # the recipe's budget (800k env steps, about 195k updates), so a first comparison over 3 seeds
  # sets it beside ours_w_buffer; each reset on a floor draws a new one (about 90 ms, worlds.md)
  steps: 800000
