# robo annotate: set each episode's task; writes paths.annotated_dataset from paths.raw_dataset.
source: recorded   # recorded (keep the record-time task) | file | template
file: null         # source=file: YAML ({episode: task}) or CSV (header episode,task); unlisted episodes keep their task
template: null     # source=template: format string over episode metadata, e.g. "go {side} around the obstacle"
