#!/usr/bin/env bash
# The outside benchmarks' tests, each in its own environment (.venv-aloha: MuJoCo 3.8.1 and
# gym-aloha; .venv-metaworld: MuJoCo 3.3.0 and metaworld, which also runs robo's own task tests
# there). Both environments are built and tested side by side; run after `bash scripts/setup.sh dev`.
set -uo pipefail
cd "$(dirname "$0")/.."
export MUJOCO_GL=egl
logs=.robo/test-outside && mkdir -p "$logs"
bash scripts/setup.sh aloha > "$logs/setup-aloha.log" 2>&1 & a=$!
bash scripts/setup.sh metaworld > "$logs/setup-metaworld.log" 2>&1 & m=$!
wait $a; sa=$?; wait $m; sm=$?
cat "$logs/setup-aloha.log" "$logs/setup-metaworld.log"
[ $sa -eq 0 ] && [ $sm -eq 0 ] || { echo "test_outside: setup failed" >&2; exit 1; }
# three processes on two cores: the ALOHA tests, the Meta-World tests, robo's own task tests on MuJoCo 3.3.0
.venv-aloha/bin/pytest -q -p no:cacheprovider tests/outside/test_aloha.py > "$logs/aloha.log" 2>&1 & a=$!
.venv-metaworld/bin/pytest -q -p no:cacheprovider tests/outside/test_metaworld.py > "$logs/metaworld.log" 2>&1 & m=$!
.venv-metaworld/bin/pytest -q -p no:cacheprovider tests/env/test_tasks.py > "$logs/tasks-mujoco-3.3.log" 2>&1 & t=$!
wait $a; ta=$?; wait $m; tm=$?; wait $t; tt=$?
echo "== aloha (.venv-aloha)"; cat "$logs/aloha.log"
echo "== metaworld (.venv-metaworld)"; cat "$logs/metaworld.log"
echo "== robo's own tasks on MuJoCo 3.3.0 (.venv-metaworld)"; cat "$logs/tasks-mujoco-3.3.log"
exit $(( ta != 0 || tm != 0 || tt != 0 ))
