#!/usr/bin/env bash
# The main job on tiny settings: `dvc repro` of the default pipeline in a git clone of HEAD, with the
# robo and dvc of one environment, training, evaluating and deploying every policy of
# pipeline.policies (a few episodes and steps: it checks that the stages run, not what they score).
#   bash scripts/tiny_pipeline.sh .venv-runtime      (CI: the main job's install, requirements/runtime.txt)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=$(realpath "${1:?usage: bash scripts/tiny_pipeline.sh VENV}")
[ -x "$venv/bin/robo" ] || { echo "tiny_pipeline: $venv has no robo (bash scripts/setup.sh)" >&2; exit 2; }
work=$(mktemp -d "${TMPDIR:-/tmp}/robo-tiny.XXXXXX")
trap 'rm -rf "$work"' EXIT
git clone -q . "$work/repo"
cd "$work/repo"
export PATH="$venv/bin:$PATH" MUJOCO_GL=egl
tiny=(record.episodes=6 record.video_codec=h264 train.steps=4 train.batch_size=8 train.save_every=4
      train.log_every=2 train.warmup_steps=1 eval.episodes=2 eval.workers=1 eval.videos=1 eval.ablation_episodes=1
      eval.overlay_demos=3 deploy.episodes=1 "deploy.latencies_ms=[100]" deploy.episode_seconds=1)
robo compose "${tiny[@]}"
policies=$(python -c 'import yaml; print(",".join(yaml.safe_load(open("params.yaml"))["pipeline"]["policies"]))')
robo compose "${tiny[@]}" "pipeline.deployed=[$policies]"
git -c user.name=ci -c user.email=ci@localhost commit -qam "tiny settings"
start=$(date +%s)
dvc repro > repro.log 2>&1 || { tail -n 40 repro.log; echo "tiny_pipeline: dvc repro FAILED with $venv" >&2; exit 1; }
# each policy trained, evaluated, deployed and in the report
python - "$policies" <<'PY'
import json, sys
from pathlib import Path

import yaml

paths = yaml.safe_load(open("params.yaml"))["paths"]
policies = sys.argv[1].split(",")
report = Path(paths["report"], "report.md").read_text()
for p in policies:
    assert Path(paths["checkpoints"], p, "model.safetensors").is_file(), f"{p}: no checkpoint"
    metrics = json.loads(Path(paths["evaluations"], p, "metrics.json").read_text())
    assert metrics["episodes"] == 2, f"{p}: {metrics['episodes']} eval episodes"
    deployed = json.loads(Path(paths["deployments"], p, "metrics.json").read_text())
    assert deployed and all(row["episodes"] == 1 for row in deployed.values()), f"{p}: deploy {deployed}"
    assert f"| {p} |" in report, f"{p}: not in the report"
print(f"tiny_pipeline: {', '.join(policies)} trained, evaluated, deployed and reported")
PY
echo "tiny_pipeline: dvc repro took $(( $(date +%s) - start )) s with $venv"
