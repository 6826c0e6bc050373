name: replay
dataset: ${paths.raw_dataset}
episodes: null
