"""`robo <stage> -m ...`: expand a Hydra sweep and run each job as its own `robo` process.

The jobs go through Hydra's launcher, so `hydra/launcher=submitit_slurm` (from
hydra-submitit-launcher, the `slurm` extra) sends the same sweep to a cluster. Every job of one
sweep carries the same ROBO_GROUP, which becomes the `robo.group` tag of its MLflow run.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from robo.console import console
from robo.errors import RoboError


def expand(overrides: list[str]) -> list[list[str]]:
    """The job override lists of a sweep, as Hydra's basic sweeper would form them."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    plain = [o for o in overrides if not o.startswith("hydra")]
    try:
        parsed = OverridesParser.create().parse_overrides(plain)
    except HydraException as exc:
        raise RoboError(f"bad sweep override: {str(exc).splitlines()[0]}") from None
    batches = BasicSweeper.split_arguments(parsed, max_batch_size=None)
    return [list(job) for batch in batches for job in batch]


def job_command(stage: str, overrides: list[str], quiet: bool, params: Path | None) -> list[str]:
    cmd = [sys.executable, "-m", "robo", stage, *overrides]
    if params is not None:
        cmd += ["--params", str(params)]
    if quiet:
        cmd.append("--quiet")
    return cmd


class _Job:
    """The task function Hydra's launcher calls once per job (picklable for remote launchers)."""

    def __init__(self, stage: str, root: str, group: str, quiet: bool, params: Path | None,
                 outputs: dict[tuple[str, ...], dict[str, str]]):
        self.stage, self.root, self.group, self.quiet, self.params = stage, root, group, quiet, params
        self.outputs = outputs  # job overrides -> the paths.* it writes, from its own config

    def __call__(self, cfg) -> int:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        overrides = list(hc.overrides.task)
        # Jobs must not overwrite each other's outputs: each writes beside the usual path,
        # e.g. data/checkpoints/diffusion@train.seed=1.
        tag = ",".join(o.replace("/", "-").replace("'", "").replace('"', "") for o in overrides)
        tag = tag or f"job{hc.job.num}"
        for key, path in self.outputs.get(tuple(sorted(overrides)), {}).items():
            if not any(o.startswith(f"paths.{key}=") for o in overrides):
                overrides.append(f"paths.{key}='{path}@{tag}'")  # quoted: the tag has , and =
        env = {**os.environ, "ROBO_GROUP": self.group}
        cmd = job_command(self.stage, overrides, self.quiet, self.params)
        proc = subprocess.Popen(cmd, cwd=self.root, env=env)
        console.print(f"job pid {proc.pid}: robo {self.stage} {' '.join(overrides)}", markup=False)
        code = proc.wait()
        # The exit code goes to a file in the sweep folder (shared storage on a cluster), so the
        # sweeping process can report failed jobs whatever launcher ran them.
        from robo import atomic

        status = Path(hc.sweep.dir) / f"job-{hc.job.num:04d}.json"
        atomic.write_json(status, {"overrides": overrides, "exit_code": code})
        return code


def multirun(stage: str, overrides: list[str], root: Path, quiet: bool = False,
             params: Path | None = None) -> int:
    """Validate every job's config first, then launch; return the exit code."""
    import hydra

    from robo.config.compose import compose, load_params
    from robo.config.validate import validate
    from stages import stages

    jobs = expand(overrides)
    writes = stages()[stage].outputs
    outputs = {}
    for job in jobs:  # fail before any work starts, with the one-line schema error
        cfg = validate(load_params(params, job) if params is not None else compose(job, root))
        # where this job writes, from the config it will run with (the params file's, with --params)
        if len(jobs) > 1:
            outputs[tuple(sorted(job))] = {key: str(cfg.paths[key]) for key in writes}
    sweep_id = time.strftime("%Y%m%d-%H%M%S") + f"-{os.getpid()}"
    group = f"sweep-{stage}-{sweep_id}"
    console.print(f"sweep {group}: {len(jobs)} job(s)")
    task = _Job(stage, str(root), group, quiet, params, outputs)
    sweep_dir = root / ".robo" / "sweeps" / sweep_id
    hydra_args = [
        "--multirun",
        *overrides,
        f"hydra.sweep.dir={sweep_dir}",
        "hydra.job.chdir=false",
    ]
    argv = sys.argv
    sys.argv = ["robo", *hydra_args]
    try:
        main = hydra.main(config_path=str(root / "conf"), config_name="config", version_base=None)
        main(task)()
    except SystemExit as exc:  # hydra reports job failures itself and exits
        return int(exc.code or 0)
    finally:
        sys.argv = argv
        from hydra.core.global_hydra import GlobalHydra

        GlobalHydra.instance().clear()
    results = [json.loads(p.read_text()) for p in sorted(sweep_dir.glob("job-*.json"))]
    failed = [r for r in results if r["exit_code"] != 0]
    if len(results) < len(jobs) or failed:
        bad = "; ".join(" ".join(r["overrides"]) for r in failed) or "jobs did not report"
        raise RoboError(f"sweep {group}: {len(failed)} of {len(jobs)} job(s) failed ({bad})")
    console.print(f"sweep {group}: {len(jobs)} job(s) succeeded")
    return 0
