name: pick_place
task: put the cube in the bin
instructions:
  - put the cube in the bin
  - place the cube into the bin
  - drop the cube in the bin
heldout_instructions:
  - move the block into the bin
heldout_families: {}             # more held-out phrasings by family, each reported on its own
fps: 30
physics_substeps: 10
episode_seconds: 7.0
cameras: [top, wrist]
image_size: 96
cube_x: [0.14, 0.21]
cube_y: [-0.04, 0.09]
cube_yaw: [-0.785, 0.785]
cube_size: 0.03
bin_center: [0.1, -0.16]
bin_jitter: [0.01, 0.01]
expert_speed: 1.0
expert_roll_noise: 0.0
expert_approach_noise: 0.0       # std (m) of the miss of its first waypoint over the cube, per demo; then it moves over it
