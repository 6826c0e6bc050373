"""The default pipeline's wall time from a fresh clone: `dvc repro` from nothing, each stage's time
from DVC's own output, and the success figures it produced beside the committed ones.

    .venv/bin/python benchmarks/pipeline_wall.py [--rev HEAD] [--keep /tmp/wall] \
        [--out reports/pipeline-wall/cpu.json]

The clone is `git clone` of this repository at --rev, its dvc.lock removed so every stage runs; the
clone's own code runs (PYTHONPATH) with this venv's packages, the way the README's main job runs
after `scripts/setup.sh`. A stage's time is from the line where DVC starts it to the line where it
starts the next (the last: to the end), so it includes DVC's own hashing and lock writing. Run it on
an otherwise idle machine: every stage uses every core.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGE = re.compile(r"Running stage '([^']+)'")


def clone(rev: str, where: Path) -> str:
    subprocess.run(["git", "clone", "-q", str(ROOT), str(where)], check=True)
    subprocess.run(["git", "-C", str(where), "checkout", "-q", rev], check=True)
    (where / "dvc.lock").unlink(missing_ok=True)
    return subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], check=True, capture_output=True,
                          text=True).stdout.strip()


def repro(where: Path) -> tuple[int, float, list[tuple[str, float]], list[str]]:
    """rc, total seconds, (stage, start second) in order, the output lines."""
    bindir = str(Path(sys.executable).parent)
    env = dict(os.environ, PYTHONPATH=str(where), PATH=f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}")
    start = time.perf_counter()
    starts, lines = [], []
    with subprocess.Popen(["dvc", "repro"], cwd=where, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True) as proc:
        for line in proc.stdout:
            lines.append(line.rstrip("\n"))
            match = STAGE.search(line)
            if match:
                starts.append((match.group(1), time.perf_counter() - start))
                print(f"{starts[-1][1]:7.1f} s  {match.group(1)}", flush=True)
    return proc.returncode, time.perf_counter() - start, starts, lines


def durations(starts: list[tuple[str, float]], total: float) -> dict[str, float]:
    ends = [t for _, t in starts[1:]] + [total]
    return {name: round(end - t, 1) for (name, t), end in zip(starts, ends, strict=True)}


def success(folder: Path) -> dict[str, float]:
    path = folder / "reports" / "report" / "metrics.json"
    if not path.is_file():
        return {}
    data = json.loads(path.read_text())
    out = {}
    for policy, figures in data.items():
        if isinstance(figures, dict) and "success_rate" in figures:
            out[policy] = figures["success_rate"]
            if "instruction_following_rate" in figures:
                out[f"{policy}.following"] = figures["instruction_following_rate"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="HEAD", help="the commit to clone")
    ap.add_argument("--keep", type=Path, default=None, help="clone here and keep it (default: a temporary folder)")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    args = ap.parse_args()
    tmp = None
    if args.keep is None:
        tmp = tempfile.mkdtemp(prefix="robo-wall-")
        where = Path(tmp) / "robo"
    else:
        where = args.keep
        if where.exists():
            raise SystemExit(f"--keep {where} exists: name a new folder")
    try:
        commit = clone(args.rev, where)
        rc, total, starts, lines = repro(where)
        if rc:
            raise SystemExit("dvc repro failed:\n" + "\n".join(lines[-30:]))
        stages = durations(starts, total)
        produced, committed = success(where), success(ROOT)
    finally:
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    print(f"dvc repro from a fresh clone of {commit[:12]}: {total:.1f} s ({total / 60:.1f} min), {len(stages)} stages")
    for key in sorted(set(produced) | set(committed)):
        new, old = produced.get(key, float("nan")), committed.get(key, float("nan"))
        print(f"  {key:<22} produced {new:.2f}   committed {old:.2f}")
    if args.out:
        sys.path.insert(0, str(ROOT))
        from robo import atomic

        atomic.write_json(args.out, {
            "command": " ".join(["python", "benchmarks/pipeline_wall.py", *sys.argv[1:]]), "commit": commit,
            "date": datetime.now(UTC).isoformat(timespec="seconds"), "cores": os.cpu_count(),
            "cpu": platform.processor() or platform.machine(), "total_s": round(total, 1), "stages_s": stages,
            "success": produced, "committed_success": committed})


if __name__ == "__main__":
    main()
