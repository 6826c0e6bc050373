# ALOHA transfer-cube (gym-aloha 0.1.5): needs .venv-aloha (bash scripts/setup.sh aloha) and robot=direct
name: aloha_transfer_cube
task: transfer the cube from the right arm to the left arm
instructions:
  - transfer the cube from the right arm to the left arm
  - pick up the cube with the right gripper and hand it to the left one
heldout_instructions:
  - hand the red cube over to the left arm
heldout_families: {}             # more held-out phrasings by family, each reported on its own
fps: 50
physics_substeps: 10
episode_seconds: 8.0      # 400 steps, as the ACT paper's scripted episodes
cameras: [top]
image_size: 96            # gym-aloha renders 480 x 640: software rendering at that size runs ~2 steps/s here
image_width: 128
expert_noise: 0.0
