# SO-100-like arm (5 joints + gripper): pick the cube, put it in the bin.
name: pick_place
task: put the cube in the bin       # task string stored with every frame
fps: 30                             # control rate (frames/s); one action per frame
physics_substeps: 10                # physics steps per control step (timestep = 1 / (fps * substeps))
episode_seconds: 7.0                # time limit; episodes end earlier once the cube rests in the bin
cameras: [top, wrist]               # rendered offscreen as observation.images.<cam>; [] for none
image_size: 96                      # camera images are image_size x image_size RGB
cube_x: [0.14, 0.21]                # cube start x range (m, base at the origin, arm faces +x)
cube_y: [-0.04, 0.09]               # cube start y range (m)
cube_yaw: [-0.785, 0.785]           # cube start yaw range (rad)
cube_size: 0.03                     # cube edge (m)
bin_center: [0.1, -0.16]            # bin centre (m)
bin_jitter: [0.01, 0.01]            # bin drawn uniformly within +- this around the centre
expert_speed: 1.0                   # expert: speed factor of its motions (2 = twice as fast)
