# robo validate: read-only checks of a LeRobot v3.0 dataset; the JSON report goes to paths.validation.
dataset: ${paths.raw_dataset}   # the dataset folder to check
check_videos: true              # decode every video frame (count, timestamps, resolution vs. data)
tolerance_s: 1.0e-4             # allowed timestamp error in seconds (LeRobot's tolerance_s)
stats_rtol: 1.0e-4              # relative tolerance of meta/stats.json min/max against the data
calibration: ${paths.calibration}/${robot.id}.json  # calibration JSON for the joint-limit check (from robo calibrate); null = skip
calibration_margin: 0.0         # widen each calibrated range by this fraction of it
