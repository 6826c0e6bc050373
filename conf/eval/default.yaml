# robo eval: roll a checkpoint out in the task's simulator.
episodes: 50              # episodes to run
seed: 100000              # episode i uses seed + i: disjoint from the recording seeds (checked)
workers: 2                # parallel worker processes
videos: 3                 # the first N episodes are saved as MP4 rollouts
n_action_steps: null      # actions executed per predicted chunk (receding horizon); null: policy's
temporal_ensemble: null   # ACT temporal ensembling coefficient k (weights exp(-k*i)); null: off
overlay_demos: 40         # expert demonstrations drawn in the obstacle overlay PNG
device: cpu
