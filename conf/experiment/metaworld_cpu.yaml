# @package _global_
# Meta-World MT10 as a language benchmark, state only, sized for a 2-core CPU (goal: <= 25 min end to
# end): each episode draws one of MT10's ten tasks; vla reads the instruction, flow_task_id gets it as a
# multi-hot of its task words (no language model), flow and bc get nothing (the scene tells the task).
# Run in the overlay environment (bash scripts/setup.sh metaworld). Composed by:
#   robo compose +experiment=metaworld_cpu -o pipelines/metaworld/params.yaml
defaults:
  - /policy@policies.flow_task_id: flow
  - override /env: metaworld
  - override /robot: direct
paths:
  root: pipelines/metaworld/data       # inside the pipeline's own DVC project (robo pipeline metaworld)
  reports: pipelines/metaworld/reports
env:
  task: do the named Meta-World task
  tasks: [reach-v3, push-v3, pick-place-v3, door-open-v3, drawer-open-v3, drawer-close-v3,
          button-press-topdown-v3, peg-insert-side-v3, window-open-v3, window-close-v3]
  episode_seconds: 2.5    # 200 steps: the experts take 50-120 (peg-insert-side up to 500, 75% success)
record:
  episodes: 100           # ~10 per task
train:
  steps: 2000
  batch_size: 64
  threads: 1              # measured beside another pipeline: two trainings on 2 cores
eval:
  episodes: 30            # ~3 per task; even episodes: the dataset's phrasings, odd: held-out ones
  ablation_episodes: 10   # x blank, swap
pipeline:
  policies: [bc, flow, flow_task_id, vla]
  deployed: []
policies:
  vla:
    steps_factor: 1.0       # train.steps (the obstacle preset trains 2/3 of them)
  flow_task_id:
    task_words: [reach, push, pick, door, drawer, open, close, button, peg, window]  # distinct per task
