# Every artefact location, declared once, relative to the project root. dvc.yaml reads them
# through ${paths.*}; stages read them from the config. Moving `root`/`reports` moves them all
# (the per-task pipelines under pipelines/ do that).
root: data                             # datasets and checkpoints (DVC-tracked outputs)
reports: reports                       # reports and metrics (small, committed by DVC's cache: false)
calibration: ${paths.root}/calibration # calibrate: one JSON per robot id
raw_dataset: ${paths.root}/raw         # record: the dataset as recorded
validation: ${paths.reports}/validate.json  # validate: the JSON report (a DVC metric)
annotated_dataset: ${paths.root}/annotated  # annotate: new version with the tasks set
dataset: ${paths.root}/dataset         # stats: final version with meta/stats.json; train reads it
checkpoints: ${paths.root}/checkpoints # train: one folder per policy below this
checkpoint: ${paths.checkpoints}/${policy.name}  # train writes <checkpoint>/, <checkpoint>_metrics.json, <checkpoint>_loss.tsv
evaluations: ${paths.reports}/eval     # eval: one folder per policy below this
evaluation: ${paths.evaluations}/${policy.name}
report: ${paths.reports}/report        # report: markdown table, metrics JSON, bar chart
