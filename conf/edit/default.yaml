# Curation: a new dataset version from existing ones, never edited in place (robo edit --help).
inputs: ["${paths.annotated_dataset}"]
keep: null
delete: null
split: null
seed: 0
remove_features: []
rename_features: {}
overwrite: false
