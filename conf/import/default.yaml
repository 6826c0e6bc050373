source: null             # required: robo import import.source=path/to/episodes_or_file
layout: auto
fps: null
task: null
state_keys: null
cameras: null
robot_type: null
overwrite: false
video_codec: h264        # as record's: libsvtav1 costs ~2x the CPU per frame
max_file_mb: 0.5         # as record's: robo stats compacts to LeRobot's sizes
