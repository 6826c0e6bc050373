# The default pipeline. Every path comes from params.yaml (written by `robo compose` from conf/,
# or by `dvc exp run` itself); each stage lists only the parameter nodes it reads, so a change
# reruns only what it affects. Stages read params.yaml through --params, never conf/ directly,
# so `dvc exp run -S key=value` reaches them.
stages:
  calibrate:
    cmd: robo calibrate --params params.yaml
    deps:
      - stages/calibrate.py
      - robo/atomic.py
      - robo/startup.py
      - robo/secrets.py
      - robo/dataset
      - robo/env
      - robo/robot
    params:
      - env
      - robot
      - calibrate
    outs:
      - ${paths.calibration}

  record:
    cmd: robo record --params params.yaml
    deps:
      - ${paths.calibration}
      - stages/record.py
      - robo/atomic.py
      - robo/startup.py
      - robo/secrets.py
      - robo/faults.py
      - robo/dataset
      - robo/env
      - robo/robot
      - robo/teleop
    params:
      - env
      - robot
      - teleop
      - record
    outs:
      - ${paths.raw_dataset}

  validate:
    cmd: robo validate --params params.yaml
    deps:
      - ${paths.raw_dataset}
      - ${paths.calibration}
      - stages/validate.py
      - robo/atomic.py
      - robo/startup.py
      - robo/secrets.py
      - robo/faults.py
      - robo/dataset
      - robo/env
      - robo/robot
    params:
      - validate
      - env
    metrics:
      - ${paths.validation}:
          cache: false

  annotate:
    cmd: robo annotate --params params.yaml
    deps:
      - ${paths.raw_dataset}
      # after validate: a failed validation exits non-zero and DVC stops the pipeline there
      - ${paths.validation}
      - stages/annotate.py
      - robo/atomic.py
      - robo/startup.py
      - robo/secrets.py
      - robo/faults.py
      - robo/dataset
    params:
      - annotate
    outs:
      - ${paths.annotated_dataset}

  stats:
    cmd: robo stats --params params.yaml
    deps:
      - ${paths.annotated_dataset}
      - stages/stats.py
      - robo/atomic.py
      - robo/startup.py
      - robo/secrets.py
      - robo/faults.py
      - robo/dataset
    params:
      - stats
    outs:
      - ${paths.dataset}

  # One training run per policy the pipeline compares (pipeline.policies: bc, act, diffusion, flow),
  # from its preset in params.yaml's `policies` node. Each lists only its own preset, so tuning
  # one policy retrains only that one; `-S 'pipeline.policies=[diffusion],[flow]'` sweeps policies.
  train:
    foreach: ${pipeline.policies}
    do:
      cmd: >-
        robo train --params params.yaml policy=${item}
        paths.checkpoint=${paths.checkpoints}/${item}
        paths.training=${paths.trainings}/${item}
      deps:
        - ${paths.dataset}
        - stages/train.py
        - robo/atomic.py
        - robo/startup.py
        - robo/secrets.py
        - robo/faults.py
        - robo/dataset
        - robo/policy
        - robo/train
      params:
        - policies.${item}
        - train
      outs:
        - ${paths.checkpoints}/${item}
      metrics:
        - ${paths.trainings}/${item}/metrics.json:
            cache: false
      plots:
        - ${paths.trainings}/${item}/loss.tsv:
            cache: false
            x: step
            y: loss

  eval:
    foreach: ${pipeline.policies}
    do:
      cmd: >-
        robo eval --params params.yaml
        paths.checkpoint=${paths.checkpoints}/${item}
        paths.evaluation=${paths.evaluations}/${item}
      deps:
        - ${paths.checkpoints}/${item}
        - ${paths.dataset}
        - ${paths.calibration}
        - stages/eval.py
        - robo/atomic.py
        - robo/startup.py
        - robo/secrets.py
        - robo/faults.py
        - robo/dataset
        - robo/edit
        - robo/env
        - robo/eval
        - robo/policy
        - robo/robot
        - robo/train
      params:
        - eval
        - env
        - robot
      outs:
        - ${paths.evaluations}/${item}/rollouts
        - ${paths.evaluations}/${item}/overlay.png
        - ${paths.evaluations}/${item}/episodes.jsonl
      metrics:
        - ${paths.evaluations}/${item}/metrics.json:
            cache: false

  report:
    cmd: robo report --params params.yaml
    deps:
      - ${paths.evaluations}
      - stages/report.py
      - robo/atomic.py
      - robo/startup.py
      - robo/secrets.py
      - robo/eval
      - robo/provenance.py
      - robo/view
    params:
      - pipeline
      - report
    outs:
      - ${paths.report}/report.md:
          cache: false
      - ${paths.report}/success.png:
          cache: false
      # robo view's page per policy (its metrics, overlay, rollout videos linked in place)
      - ${paths.report}/view:
          cache: false
      # the commit, date and machine of the run (the docs' results pages name them)
      - ${paths.report}/run.json:
          cache: false
    metrics:
      - ${paths.report}/metrics.json:
          cache: false
    plots:
      - ${paths.report}/success.json:
          cache: false
          x: success_rate       # bar_horizontal: the value on x, the category on y
          y: policy
          template: bar_horizontal

  # Asynchronous inference in simulation, per policy: its checkpoint behind the policy server, the
  # robot client's control loop at the task's rate, sync vs async vs async + real-time chunking under
  # deploy.latencies_ms of injected latency (benchmarks/deploy_latency.py runs the full table),
  # for the policies of pipeline.deployed.
  deploy:
    foreach: ${pipeline.deployed}
    do:
      cmd: >-
        robo deploy --params params.yaml deploy.action=bench
        paths.checkpoint=${paths.checkpoints}/${item}
        paths.deployment=${paths.deployments}/${item}
      deps:
        - ${paths.checkpoints}/${item}
        - ${paths.calibration}
        - stages/deploy.py
        - robo/atomic.py
        - robo/startup.py
        - robo/secrets.py
        - robo/faults.py
        - robo/dataset
        - robo/deploy
        - robo/env
        - robo/eval
        - robo/policy
        - robo/robot
        - robo/train
      params:
        - deploy
        - env
        - robot
      outs:
        - ${paths.deployments}/${item}/latency.png
        - ${paths.deployments}/${item}/episodes.jsonl
      metrics:
        - ${paths.deployments}/${item}/metrics.json:
            cache: false
