overwrite: true
min_range_ticks: 200
sweep_seconds: 1.5
