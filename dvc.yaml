# The default pipeline. Every path comes from params.yaml (written by `robo compose` from conf/,
# or by `dvc exp run` itself); each stage lists only the parameter nodes it reads, so a change
# reruns only what it affects. Stages read params.yaml through --params, never conf/ directly,
# so `dvc exp run -S key=value` reaches them.
stages:
  calibrate:
    cmd: robo calibrate --params params.yaml
    deps:
      - robo/robots
    params:
      - robot
      - calibrate
    outs:
      - ${paths.calibration}

  record:
    cmd: robo record --params params.yaml
    deps:
      - ${paths.calibration}
      - robo/sim
      - robo/robots
      - robo/dataset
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
      - robo/dataset
    params:
      - validate
    metrics:
      - ${paths.validation}:
          cache: false

  annotate:
    cmd: robo annotate --params params.yaml
    deps:
      - ${paths.raw_dataset}
      # after validate: a failed validation exits non-zero and DVC stops the pipeline there
      - ${paths.validation}
      - robo/dataset
    params:
      - annotate
    outs:
      - ${paths.annotated_dataset}

  stats:
    cmd: robo stats --params params.yaml
    deps:
      - ${paths.annotated_dataset}
      - robo/dataset
    params:
      - stats
    outs:
      - ${paths.dataset}
