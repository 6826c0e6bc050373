# robo stats: recompute meta/stats.json streaming; writes paths.dataset from paths.annotated_dataset.
image_samples_per_episode: 20   # frames per episode sampled for the per-channel image stats
bins: 4096                      # histogram bins per dimension for the dataset-wide quantiles
