# @package _global_
# pick_place at paper scale on a GPU: the *_gpu policy presets and the gpu trainer.
#   robo compose +experiment=pick_place_gpu -o pipelines/pick_place/params.yaml
defaults:
  - override /env: pick_place
  - override /train: gpu
  - override /policy@policies.act: act_gpu
  - override /policy@policies.diffusion: diffusion_gpu
  - override /policy@policies.flow: flow_gpu
paths:
  root: pipelines/pick_place/data       # inside the pipeline's own DVC project (robo pipeline pick_place)
  reports: pipelines/pick_place/reports
record:
  episodes: 200
eval:
  episodes: 50
  camera_codec: true      # frames as training decoded them: +9 and +11.5 points for act here (README)
  workers: 8
