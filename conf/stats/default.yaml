image_samples_per_episode: 20
bins: 4096
compact: true
