# Every artefact location, declared once, relative to the project root. dvc.yaml reads them
# through ${paths.*}; stages read them from the config. Moving `root`/`reports` moves them all
# (the per-task pipelines under pipelines/ do that).
root: data
reports: reports
calibration: ${paths.root}/calibration
raw_dataset: ${paths.root}/raw
validation: ${paths.reports}/validate.json
annotated_dataset: ${paths.root}/annotated
edited_dataset: ${paths.root}/edited     # robo edit writes here (no stage of the default DAG reads it)
dataset: ${paths.root}/dataset
checkpoints: ${paths.root}/checkpoints
checkpoint: ${paths.checkpoints}/${policy.name}
trainings: ${paths.reports}/train
training: ${paths.trainings}/${policy.name}   # the training's metrics.json and loss.tsv (small, git-tracked)
evaluations: ${paths.reports}/eval
evaluation: ${paths.evaluations}/${policy.name}
rollouts: ${paths.evaluation}/rollouts/dataset   # eval.save_dataset=true: the rollouts as a dataset (DVC-tracked with rollouts/)
report: ${paths.reports}/report
deployments: ${paths.reports}/deploy
deployment: ${paths.deployments}/${policy.name}
