overwrite: true           # recalibrate even if paths.calibration/<robot.id>.json exists
min_range_ticks: 200      # a joint moving fewer encoder ticks between its limits is an error (stuck)
sweep_seconds: 1.5        # longest push of one joint towards one limit (sim seconds)
