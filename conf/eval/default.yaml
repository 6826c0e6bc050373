episodes: 50
seed: 100000
workers: 2
videos: 3
n_action_steps: null
temporal_ensemble: null
instructions: both       # even episodes: the dataset's phrasings; odd: held-out ones
ablations: [blank, swap] # also run with the instruction blanked / swapped for another task's
ablation_episodes: 10
overlay_demos: 40
device: cpu
