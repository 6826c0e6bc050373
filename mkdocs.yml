# The docs site: `mkdocs build --strict` (CI builds it; broken links and missing pages fail), or
# `mkdocs serve` to read it locally. Generated pages (docs/reference/, docs/results/) come from
# `robo docs`; a test fails when they are stale.
site_name: robo
site_description: Declarative robot-learning pipelines - record, validate, annotate, train, evaluate and deploy policies as DVC stages with Hydra configs and MLflow tracking.
docs_dir: docs
site_dir: .robo/site
use_directory_urls: false   # the built site opens from file:// as well as from a server
theme:
  name: material
  font: false               # no web fonts: the site needs no network
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    scheme: default
    primary: indigo
plugins:
  - search
  - offline                 # search and navigation work from file://, with no server
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: [docs]
      check_paths: true
# the parameter tables are included into the stage, policy and task pages (pymdownx.snippets)
exclude_docs: |
  reference/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
extra:
  # the offline plugin's search shim, vendored (scripts/vendor_docs.py) instead of loaded from a CDN
  polyfills:
    - assets/iframe-worker-shim.js
nav:
  - Home: index.md
  - Getting started:
      - Install: getting-started/install.md
      - First run: getting-started/first-run.md
      - Your own data: getting-started/own-data.md
  - Concepts:
      - Stages and the DAG: concepts/stages.md
      - One configuration: concepts/configuration.md
      - Tracking and lineage: concepts/tracking.md
      - Data safety: concepts/data-safety.md
  - Stages:
      - stages/index.md
      - calibrate: stages/calibrate.md
      - record: stages/record.md
      - import: stages/import.md
      - validate: stages/validate.md
      - annotate: stages/annotate.md
      - edit: stages/edit.md
      - stats: stages/stats.md
      - train: stages/train.md
      - eval: stages/eval.md
      - report: stages/report.md
      - deploy: stages/deploy.md
  - Policies: policies.md
  - Tasks: tasks.md
  - Deploying: deploy.md
  - Scaling out: scaling.md
  - Importing data: importing.md
  - The viewer: viewer.md
  - Troubleshooting: troubleshooting.md
  - Results:
      - results/index.md
      - default (obstacle): results/default.md
      - ALOHA transfer-cube: results/aloha.md
      - Meta-World MT10: results/metaworld.md
  - Experiment notes:
      - notes/index.md
      - pick_place cameras: notes/pick_place.md
      - Language (pick_place_multi): notes/language.md
      - ALOHA and Meta-World: notes/outside.md
      - Speed measurements: notes/speed.md
  - Development:
      - Tests and CI: development/testing.md
      - Adding a policy, task or stage: development/extending.md
