# Generated from the top-level dvc.yaml by `robo pipeline language_oracle`; do not edit by hand.
# Its own DVC project: run DVC here (`cd pipelines/language_oracle && dvc repro`, `dvc exp run -S ...`).
# Parameters: params.yaml (`robo compose +experiment=language_oracle_cpu -o pipelines/language_oracle/params.yaml`).
stages:
  calibrate:
    cmd: robo calibrate --params params.yaml
    deps:
    - ../../stages/calibrate.py
    - ../../robo/atomic.py
    - ../../robo/startup.py
    - ../../robo/secrets.py
    - ../../robo/dataset
    - ../../robo/env
    - ../../robo/robot
    outs:
    - ../../${paths.calibration}
    params:
    - env
    - robot
    - calibrate
  record:
    cmd: robo record --params params.yaml
    deps:
    - ../../${paths.calibration}
    - ../../stages/record.py
    - ../../robo/atomic.py
    - ../../robo/startup.py
    - ../../robo/secrets.py
    - ../../robo/faults.py
    - ../../robo/dataset
    - ../../robo/env
    - ../../robo/robot
    - ../../robo/teleop
    outs:
    - ../../${paths.raw_dataset}
    params:
    - env
    - robot
    - teleop
    - record
  validate:
    cmd: robo validate --params params.yaml
    deps:
    - ../../${paths.raw_dataset}
    - ../../${paths.calibration}
    - ../../stages/validate.py
    - ../../robo/atomic.py
    - ../../robo/startup.py
    - ../../robo/secrets.py
    - ../../robo/faults.py
    - ../../robo/dataset
    - ../../robo/env
    - ../../robo/robot
    metrics:
    - ../../${paths.validation}:
        cache: false
    params:
    - validate
    - env
  annotate:
    cmd: robo annotate --params params.yaml
    deps:
    - ../../${paths.raw_dataset}
    - ../../${paths.validation}
    - ../../stages/annotate.py
    - ../../robo/atomic.py
    - ../../robo/startup.py
    - ../../robo/secrets.py
    - ../../robo/faults.py
    - ../../robo/dataset
    outs:
    - ../../${paths.annotated_dataset}
    params:
    - annotate
  stats:
    cmd: robo stats --params params.yaml
    deps:
    - ../../${paths.annotated_dataset}
    - ../../stages/stats.py
    - ../../robo/atomic.py
    - ../../robo/startup.py
    - ../../robo/secrets.py
    - ../../robo/faults.py
    - ../../robo/dataset
    outs:
    - ../../${paths.dataset}
    params:
    - stats
  train:
    do:
      cmd: robo train --params params.yaml policy=${item} paths.checkpoint=${paths.checkpoints}/${item}
        paths.training=${paths.trainings}/${item}
      deps:
      - ../../${paths.dataset}
      - ../../stages/train.py
      - ../../robo/atomic.py
      - ../../robo/startup.py
      - ../../robo/secrets.py
      - ../../robo/faults.py
      - ../../robo/dataset
      - ../../robo/policy
      - ../../robo/train
      metrics:
      - ../../${paths.trainings}/${item}/metrics.json:
          cache: false
      outs:
      - ../../${paths.checkpoints}/${item}
      params:
      - policies.${item}
      - train
      plots:
      - ../../${paths.trainings}/${item}/loss.tsv:
          cache: false
          x: step
          y: loss
    foreach: ${pipeline.policies}
  eval:
    do:
      cmd: robo eval --params params.yaml paths.checkpoint=${paths.checkpoints}/${item} paths.evaluation=${paths.evaluations}/${item}
      deps:
      - ../../${paths.checkpoints}/${item}
      - ../../${paths.dataset}
      - ../../${paths.calibration}
      - ../../stages/eval.py
      - ../../robo/atomic.py
      - ../../robo/startup.py
      - ../../robo/secrets.py
      - ../../robo/faults.py
      - ../../robo/dataset
      - ../../robo/edit
      - ../../robo/env
      - ../../robo/eval
      - ../../robo/policy
      - ../../robo/robot
      - ../../robo/train
      metrics:
      - ../../${paths.evaluations}/${item}/metrics.json:
          cache: false
      outs:
      - ../../${paths.evaluations}/${item}/rollouts
      - ../../${paths.evaluations}/${item}/episodes.jsonl
      params:
      - eval
      - env
      - robot
    foreach: ${pipeline.policies}
  report:
    cmd: robo report --params params.yaml
    deps:
    - ../../${paths.evaluations}
    - ../../stages/report.py
    - ../../robo/atomic.py
    - ../../robo/startup.py
    - ../../robo/secrets.py
    - ../../robo/eval
    - ../../robo/provenance.py
    - ../../robo/view
    metrics:
    - ../../${paths.report}/metrics.json:
        cache: false
    outs:
    - ../../${paths.report}/report.md:
        cache: false
    - ../../${paths.report}/success.png:
        cache: false
    - ../../${paths.report}/view:
        cache: false
    - ../../${paths.report}/run.json:
        cache: false
    params:
    - pipeline
    - report
    plots:
    - ../../${paths.report}/success.json:
        cache: false
        template: bar_horizontal
        x: success_rate
        y: policy
  deploy:
    do:
      cmd: robo deploy --params params.yaml deploy.action=bench paths.checkpoint=${paths.checkpoints}/${item}
        paths.deployment=${paths.deployments}/${item}
      deps:
      - ../../${paths.checkpoints}/${item}
      - ../../${paths.calibration}
      - ../../stages/deploy.py
      - ../../robo/atomic.py
      - ../../robo/startup.py
      - ../../robo/secrets.py
      - ../../robo/faults.py
      - ../../robo/dataset
      - ../../robo/deploy
      - ../../robo/env
      - ../../robo/eval
      - ../../robo/policy
      - ../../robo/robot
      - ../../robo/train
      metrics:
      - ../../${paths.deployments}/${item}/metrics.json:
          cache: false
      outs:
      - ../../${paths.deployments}/${item}/latency.png
      - ../../${paths.deployments}/${item}/episodes.jsonl
      params:
      - deploy
      - env
      - robot
    foreach: ${pipeline.deployed}
