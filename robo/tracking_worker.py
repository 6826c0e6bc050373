"""The process that talks to MLflow for one stage run, beside the stage.

Importing MLflow and opening its store take 2-3 s of CPU (docs/notes/speed.md); a stage spawns this
process as its run begins (robo/tracking.py), so that cost runs on another core while the stage
works. It reads JSON lines on stdin: first the run to open, then the calls to make in order (`params`,
`metrics`, `tags`, `artifact`, `artifacts`), then `end` with the status. It prints one JSON line when
the run is open (`{"open": true}` or `{"error": ...}`) and one when it is done (`{"done": true}` or
`{"error": ...}`). Nothing here is executed from a config: the calls are a fixed set of names.
"""

from __future__ import annotations

import json
import os
import queue
import sys
import threading


def _reader(lines: queue.Queue) -> None:
    """Drains stdin from the start, so the stage never blocks on a full pipe while MLflow imports."""
    for line in sys.stdin:
        lines.put(line)
    lines.put(None)


_replies = None  # the stage's pipe; MLflow's own prints (a run's link) go to stderr instead


def _say(**reply) -> None:
    _replies.write(json.dumps(reply) + "\n")
    _replies.flush()


def _open(mlflow, op: dict) -> None:
    from robo.tracking import _experiment, _retry

    mlflow.set_tracking_uri(op["uri"])
    _retry(lambda: _experiment(mlflow, op["experiment"], op.get("artifact_location")))
    _retry(lambda: mlflow.start_run(run_name=op["name"], tags=op["tags"]))


def _call(mlflow, op: dict) -> None:
    from robo.tracking import _retry

    kind = op["op"]
    if kind == "params":
        _retry(lambda: mlflow.log_params(op["params"]))
    elif kind == "metrics":
        _retry(lambda: mlflow.log_metrics(op["metrics"], step=op.get("step")))
    elif kind == "tags":
        _retry(lambda: mlflow.set_tags(op["tags"]))
    elif kind == "artifact":
        _retry(lambda: mlflow.log_artifact(op["path"], artifact_path=op.get("artifact_path")))
    elif kind == "artifacts":
        _retry(lambda: mlflow.log_artifacts(op["path"], artifact_path=op.get("artifact_path")))
    else:
        raise ValueError(f"unknown tracking call {kind!r}")


def main() -> None:
    from robo import startup

    global _replies

    startup.begin()
    _replies = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=_reader, args=(lines,), daemon=True).start()
    import logging

    logging.getLogger("alembic").setLevel(logging.WARNING)
    import mlflow

    from robo.tracking import TrackingFailed, _retry

    startup.ready()
    first = lines.get()
    if first is None:  # the stage went away before it said which run
        return
    try:
        _open(mlflow, json.loads(first))
    except TrackingFailed as exc:
        _say(error=str(exc))
        return
    _say(open=True)
    status, error = "FAILED", None
    while (line := lines.get()) is not None:
        op = json.loads(line)
        if op["op"] == "end":
            status = op["status"]
            break
        if error is None:  # after a failure the run stays open only to be ended
            try:
                _call(mlflow, op)
            except TrackingFailed as exc:
                error = str(exc)
    try:
        _retry(lambda: mlflow.end_run(status))
    except TrackingFailed as exc:
        error = error or str(exc)
    _say(**({"error": error} if error else {"done": True}))
    startup.end()


if __name__ == "__main__":
    main()
