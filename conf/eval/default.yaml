episodes: 50
seed: 100000
workers: 2
videos: 3
n_action_steps: null
temporal_ensemble: null
instructions: both       # even episodes: the dataset's phrasings; odd: held-out ones
overlay_demos: 40
device: cpu
