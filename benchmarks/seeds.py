"""Training seeds: each policy trained and evaluated once per seed on one dataset; the table
gives per-seed success, mean and range, and the Wilson 95% interval of the pooled episodes.

    (cd pipelines/pick_place && dvc repro stats)     # the preset's dataset, once
    .venv/bin/python benchmarks/seeds.py --params pipelines/pick_place/params.yaml \
        --policies act diffusion flow bc --seeds 0 1 2 --out runs/seeds [--jobs 2] [-- key=value ...]

Each (policy, seed) runs the real CLI: `robo train ... policy=P train.seed=S` then `robo eval` on
the same `eval.seed` episodes for every row, so seeds and policies are paired. A pair whose
`metrics.json` exists is reused, so an interrupted run resumes. `--jobs 2` runs two pairs side by
side, each with one torch thread (two default-threaded trainings on 2 cores oversubscribe). Words
after `--` are Hydra overrides for both commands (e.g. env.episode_seconds=8). Writes
`<out>/seeds.json` and prints a Markdown table; `--table-only` tabulates the finished pairs.
`--checkpoints <earlier out>/checkpoints` trains nothing and evaluates that run's checkpoints, so an
inference setting is compared on the same trained policies (e.g. `-- eval.n_action_steps=32`).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from robo.eval.metrics import wilson_interval


def run_pair(args: argparse.Namespace, policy: str, seed: int) -> dict:
    out = Path(args.out)
    name = f"{policy}_s{seed}"
    ckpt, evaluation = Path(args.checkpoints or out / "checkpoints") / name, out / "eval" / name
    metrics = evaluation / "metrics.json"
    timing = out / "timing" / f"{name}.json"
    threads = 1 if args.jobs > 1 else args.threads
    common = ["--params", args.params, f"policy={policy}", *args.overrides]
    if not metrics.is_file():
        log = out / "logs" / f"{name}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        timing.parent.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        with open(log, "w") as fh:
            if args.checkpoints is None:
                subprocess.run([sys.executable, "-m", "robo", "train", *common, f"train.seed={seed}",
                                f"train.threads={threads}", f"paths.checkpoint={ckpt}",
                                f"paths.training={out / 'train' / name}"], stdout=fh, stderr=subprocess.STDOUT,
                               check=True)
            t1 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "robo", "eval", *common, f"paths.checkpoint={ckpt}",
                            f"paths.evaluation={evaluation}", f"eval.episodes={args.episodes}", "eval.videos=0",
                            "eval.ablations=[]", f"eval.workers={1 if args.jobs > 1 else 2}"],
                           stdout=fh, stderr=subprocess.STDOUT, check=True)
        trained = {"train_s": t1 - t0} if args.checkpoints is None else {}
        timing.write_text(json.dumps({**trained, "eval_s": time.perf_counter() - t1}))
    m = json.loads(metrics.read_text())
    t = json.loads(timing.read_text()) if timing.is_file() else {}
    return {"policy": policy, "seed": seed, "success_rate": m["success_rate"], "episodes": m["episodes"],
            "failure_modes": m.get("failure_modes", {}), "following": m.get("instruction_following_rate"), **t}


def table(rows: list[dict], policies: list[str]) -> list[dict]:
    out = []
    for p in policies:
        mine = sorted((r for r in rows if r["policy"] == p), key=lambda r: r["seed"])
        if not mine:
            continue
        rates = [r["success_rate"] for r in mine]
        wins = sum(round(r["success_rate"] * r["episodes"]) for r in mine)
        n = sum(r["episodes"] for r in mine)
        lo, hi = wilson_interval(wins, n)
        modes: dict[str, float] = {}
        for r in mine:
            for k, v in r["failure_modes"].items():
                modes[k] = modes.get(k, 0.0) + v * r["episodes"] / n
        out.append({"policy": p, "seeds": [r["seed"] for r in mine], "per_seed": rates,
                    "mean": sum(rates) / len(rates), "min": min(rates), "max": max(rates),
                    "pooled": [wins, n], "ci95": [lo, hi], "failure_modes": modes,
                    "train_s": [round(r.get("train_s", 0)) for r in mine],
                    "following": [r.get("following") for r in mine]})
    return out


def write_report(folder: Path, args: argparse.Namespace, rows: list[dict], summary: list[dict]) -> None:
    """The small files of a seed study, to commit: the table, the command, the provenance, each pair's metrics."""
    import shlex

    from robo import atomic, provenance
    from robo.project import find_root

    argv = sys.argv[1:]
    if "--report" in argv:  # the command without where its report went
        i = argv.index("--report")
        argv = argv[:i] + argv[i + 2:]
    argv = [a for a in argv if a != "--table-only"]  # a tabulation reports the run that made the pairs
    command = "benchmarks/seeds.py " + shlex.join(argv)
    atomic.write_json(folder / "seeds.json", {"command": command, "params": args.params, "overrides": args.overrides,
                                              "run": provenance.record(find_root()), "rows": rows,
                                              "summary": summary})
    for r in rows:
        name = f"{r['policy']}_s{r['seed']}"
        atomic.write_text(folder / f"{name}.json", (Path(args.out) / "eval" / name / "metrics.json").read_text())


def main() -> None:
    argv = sys.argv[1:]
    overrides = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[:argv.index("--")] if "--" in argv else argv
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", required=True)
    ap.add_argument("--policies", nargs="+", required=True)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--out", required=True)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2, help="torch threads with --jobs 1")
    ap.add_argument("--table-only", action="store_true", help="tabulate the finished pairs, run nothing")
    ap.add_argument("--report", default=None, help="also write seeds.json and each pair's metrics.json here (small "
                    "files to commit, e.g. pipelines/<name>/reports/seeds), with the command and the run's provenance")
    ap.add_argument("--checkpoints", default=None,
                    help="evaluate the checkpoints of an earlier run (its <out>/checkpoints) instead of training")
    args = ap.parse_args(argv)
    args.overrides = overrides
    pairs = [(p, s) for s in args.seeds for p in args.policies]
    if args.table_only:
        pairs = [(p, s) for p, s in pairs if (Path(args.out) / "eval" / f"{p}_s{s}" / "metrics.json").is_file()]
    with ThreadPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(lambda ps: run_pair(args, *ps), pairs))
    summary = table(rows, args.policies)
    Path(args.out, "seeds.json").write_text(json.dumps({"params": args.params, "overrides": overrides,
                                                         "rows": rows, "summary": summary}, indent=1))
    if args.report:
        write_report(Path(args.report), args, rows, summary)
    print("| policy | " + " | ".join(f"seed {s}" for s in args.seeds)
          + " | mean | range | pooled 95% interval | failures (pooled) |")
    print("|---|" + "---:|" * (len(args.seeds) + 3) + "---|")
    for s in summary:
        per = {seed: rate for seed, rate in zip(s["seeds"], s["per_seed"], strict=True)}
        cells = [f"{100 * per[x]:.0f}%" if x in per else "" for x in args.seeds]
        ranked = sorted(s["failure_modes"].items(), key=lambda kv: -kv[1])
        modes = ", ".join(f"{k} {100 * v:.0f}%" for k, v in ranked if v)
        print(f"| {s['policy']} | " + " | ".join(cells) + f" | {100 * s['mean']:.0f}% | "
              f"{100 * s['min']:.0f}–{100 * s['max']:.0f}% | {100 * s['ci95'][0]:.0f}–{100 * s['ci95'][1]:.0f}% "
              f"({s['pooled'][0]}/{s['pooled'][1]}) | {modes} |")
    for s in summary:  # a language policy's other figure: does it pass on the side it was told
        if s["policy"] == "vla" and all(f is not None for f in s["following"]):
            print(f"{s['policy']} follows the instruction: " + ", ".join(f"{100 * f:.0f}%" for f in s["following"])
                  + f" (mean {100 * sum(s['following']) / len(s['following']):.0f}%)")


if __name__ == "__main__":
    main()
