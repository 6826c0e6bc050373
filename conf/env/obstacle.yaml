# Planar two-link arm: bring the hand past the post to the goal (multimodal: left or right).
name: obstacle
task: move the hand to the goal     # task string stored with every frame
fps: 30                             # control rate (frames/s); one action per frame
physics_substeps: 10                # physics steps per control step (timestep = 1 / (fps * substeps))
episode_seconds: 4.0                # time limit; episodes end earlier on success or collision
cameras: []                         # [] or [top]: rendered offscreen as observation.images.<cam>
image_size: 96                      # camera images are image_size x image_size RGB
start_center: [0.0, 0.08]           # hand start region centre (m, top view; base at the origin)
start_jitter: [0.02, 0.01]          # start drawn uniformly within +- this around the centre
goal_center: [0.0, 0.25]            # goal region centre (m)
goal_jitter: [0.0, 0.0]             # goal drawn within +- this; the goal is not observed, so keep it fixed
obstacle_center: [0.0, 0.17]        # the post in the middle (m)
obstacle_radius: 0.03               # post radius (m)
goal_tolerance: 0.02                # success: hand within this distance of the goal (m)
terminate_on_collision: true        # touching the post ends the episode as a failure
expert_clearance: 0.075             # expert: distance of its via point from the post centre (m)
expert_approach: 0.06              # expert: both sides head straight for the post until this far from it (m)
expert_seconds: [1.5, 2.0]          # expert: duration of its motion, drawn per episode (s)
