episodes: 100             # episodes THIS run records; with resume=true, N MORE are appended
seed: 0                   # base seed: episode k, take a gets SeedSequence([seed, k, a])
resume: false             # append to the dataset at paths.raw_dataset instead of creating it
overwrite: false          # delete an existing dataset at paths.raw_dataset first
discard_failed: true      # drop failed expert takes and record the episode again
max_attempts: 5           # takes per episode before giving up with an error
realtime: false           # pace the loop to the wall clock (else as fast as the sim runs)
video_codec: h264         # camera videos: h264, or libsvtav1 (AV1, LeRobot's default; ~2x the
                          # recording CPU per frame here, see benchmarks/sim_record.py)
