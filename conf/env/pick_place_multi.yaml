name: pick_place_multi
task: put the named cube on the named pad
instructions:                    # {object}: a colour of `objects`; {target}: a name of `targets`
  - put the {object} cube on the {target} pad
  - place the {object} block onto the {target} target
  - move the {object} cube to the {target} pad
heldout_instructions:            # eval only: paraphrases in the dataset's words
  - pick up the {object} cube and set it on the {target} pad
  - the {target} pad needs the {object} block
heldout_families:                # eval only, each reported on its own: language, not vocabulary
  synonyms:                      # words no training phrasing has for the cube and the pad
    - put the {object} square on the {target} mat
    - set the {object} cuboid down on the {target} tray
  reordered:                     # the pad named before the cube
    - onto the {target} pad, the {object} cube
    - the {target} pad is where the {object} cube goes
  distractor:                    # another cube named, not to be moved
    - leave the {other_object} cube where it is and put the {object} cube on the {target} pad
    - do not touch the {other_object} cube; put the {object} cube on the {target} pad
  spatial:                       # the pad by where it is
    - put the {object} cube on the pad on the {target}
    - the {object} cube belongs on the pad to the {target}
fps: 30
physics_substeps: 10
episode_seconds: 8.0             # the expert takes ~4.8 s (pick_place's plan), pads are a little further
cameras: [top, wrist]
image_size: 96
objects: [red, green, blue]
targets: [left, right]           # left: +y, the arm's left hand as it faces +x
target_centers: [[0.11, 0.175], [0.11, -0.175]]
target_jitter: [0.01, 0.01]
target_size: 0.07
cube_x: [0.11, 0.21]             # within the arm's reach (~0.24 m) with the tool pointing down
cube_y: [-0.1, 0.1]
cube_yaw: [-0.785, 0.785]
cube_size: 0.03
cube_spacing: 0.065              # the open fingers reach 4 cm from the grasp centre
expert_speed: 1.0
environment_state: false         # true: + observation.environment_state, the cubes' and pads' poses
expert_roll_noise: 0.0           # std (rad) of the expert's grasp-roll offset per demo (pick_place's option)
expert_approach_noise: 0.0       # std (m) of the miss of its first waypoint over the cube, per demo; then it moves over it
