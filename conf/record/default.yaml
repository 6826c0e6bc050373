episodes: 100
seed: 0
resume: false
overwrite: false
discard_failed: true
max_attempts: 5
instructions_per_scene: 1  # >1: episodes in groups that start from one scene, each told another goal
realtime: false
video_codec: h264        # libsvtav1 (LeRobot's default) costs ~2x the recording CPU per frame here (benchmarks/sim_record.py)
max_file_mb: 0.5           # small: a save remuxes at most this; robo stats compacts to LeRobot's sizes
