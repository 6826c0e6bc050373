# Replays the actions of an existing dataset, each episode from its recorded seed.
name: replay
dataset: ${paths.raw_dataset}   # dataset whose actions are replayed (record into another paths.raw_dataset)
episodes: null                  # source episodes to replay, cycled; null: all, in order
