# Every artefact location, declared once, relative to the project root. dvc.yaml reads them
# through ${paths.*}; stages read them from the config.
calibration: data/calibration          # calibrate: one JSON per robot id
raw_dataset: data/raw                  # record: the dataset as recorded
validation: reports/validate.json      # validate: the JSON report (a DVC metric)
annotated_dataset: data/annotated      # annotate: new version with the tasks set
dataset: data/dataset                  # stats: final version with meta/stats.json; train reads it
checkpoints: data/checkpoints          # train: one folder per policy below this
checkpoint: ${paths.checkpoints}/${policy.name}
evaluations: reports/eval              # eval: one folder per policy below this
evaluation: ${paths.evaluations}/${policy.name}
report: reports/report                 # report: markdown table and bar chart
