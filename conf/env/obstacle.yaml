name: obstacle
task: move the hand to the goal
instructions:                    # {expert_side}: left or right, the side the expert takes
  - pass the post on the {expert_side}
  - go around the obstacle on its {expert_side} side
  - keep to the {expert_side} of the post
  - take the {expert_side} way around the post
heldout_instructions:            # eval only
  - steer {expert_side} of the obstacle
  - go past the pole on the {expert_side}
heldout_families: {}             # more held-out phrasings by family, each reported on its own
fps: 30
physics_substeps: 10
episode_seconds: 4.0
cameras: []
image_size: 96
start_center: [0.0, 0.08]
start_jitter: [0.02, 0.01]
goal_center: [0.0, 0.25]
goal_jitter: [0.0, 0.0]          # fixed: the goal is not observed, so a moving one cannot be learnt
obstacle_center: [0.0, 0.17]
obstacle_radius: 0.03
goal_tolerance: 0.02
terminate_on_collision: true
expert_clearance: 0.075
expert_approach: 0.06            # the branch 6 cm before the post: until then the state does not tell the sides apart (bc 28%)
expert_seconds: [1.5, 2.0]
