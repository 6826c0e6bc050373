episodes: 50
seed: 100000
workers: 2
videos: 3
n_action_steps: null
temporal_ensemble: null
num_inference_steps: null  # these four: inference-only overrides of the checkpoint's (metrics.json "inference")
guidance_scale: null     # vla: classifier-free guidance (a checkpoint trained with instruction_dropout)
rtc: false               # true: each chunk continues the previous one's unexecuted actions (README)
instructions: both       # even episodes: the dataset's phrasings; odd: held-out ones
ablations: [blank, swap] # also run with the instruction blanked / swapped for another task's
ablation_episodes: 10
camera_codec: false      # true: frames through the dataset's codec first (see README, Policies that see)
save_dataset: false     # true: the rollouts as a LeRobot dataset at paths.rollouts (robo view, robo edit)
overlay_demos: 40
device: cpu
