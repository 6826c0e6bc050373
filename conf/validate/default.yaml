dataset: ${paths.raw_dataset}
check_videos: true
tolerance_s: 1.0e-4
stats_rtol: 1.0e-4
calibration: ${paths.calibration}/${robot.id}.json
calibration_margin: 0.0
clear_quarantine: false
