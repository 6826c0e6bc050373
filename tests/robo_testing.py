"""Helpers shared by the test folders: configs from conf/, tiny policies, the real CLI, a throwaway project."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

from robo.config import preset

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["ROOT", "TINY_VISION", "clone_project", "config", "copy_project", "git", "load_benchmark", "preset", "robo",
           "robo_cmd", "run_stage", "sigint_default", "tiny_policy", "vision"]

TINY_VISION = {"channels": [8, 16], "keypoints": 8, "feature_dim": 16}
TINY = {
    "bc": dict(hidden_dims=[64, 64], horizon=8, n_action_steps=4),
    "act": dict(dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1, n_vae_encoder_layers=1,
                latent_dim=8, horizon=8, n_action_steps=4),
    "diffusion": dict(down_dims=[16, 32], time_embed_dim=16, horizon=8, n_action_steps=4),
    "flow": dict(down_dims=[16, 32], time_embed_dim=16, horizon=8, n_action_steps=4),
    "vla": dict(dim_model=32, n_heads=2, dim_feedforward=64, n_prefix_layers=1, n_expert_layers=1, image_grid=2,
                horizon=8, n_action_steps=4),
}


def load_benchmark(name: str):
    """The script benchmarks/<name>.py as a module (the benchmarks are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(f"benchmark_{name}", ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def tiny_policy(name: str, **values):
    """Policy `name` from conf/ at a size that trains in seconds on one core."""
    vision = {**TINY_VISION, **values.pop("vision", {})}
    return preset("policy", name, **{**TINY[name], "vision": vision, **values})


def vision(**values):
    """A camera-encoder config: conf/'s with these values changed."""
    return preset("policy", "bc", vision=values).vision


def config(tmp: Path, *overrides: str):
    """The validated composed config, calibration and dataset paths under `tmp`, tracking off."""
    from robo.config import compose, validate

    base = [f"paths.calibration={tmp / 'cal'}", f"paths.raw_dataset={tmp / 'raw'}", "tracking.enabled=false"]
    return validate(compose([*base, *overrides], root=ROOT))


def sigint_default() -> None:
    """A Popen preexec_fn: Ctrl-C keeps its default meaning in the child even when the tests run in
    a background job (which inherits SIGINT ignored, and Python then never raises KeyboardInterrupt)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def run_stage(name: str, cfg):
    """Run stage `name`'s `run` on a validated config in this process (no MLflow run)."""
    from stages import stages

    stage = stages()[name]
    return stage.fn(stage.view(cfg))


GIT_ENV = {"GIT_AUTHOR_NAME": "robo tests", "GIT_AUTHOR_EMAIL": "tests@robo", "GIT_COMMITTER_NAME": "robo tests",
           "GIT_COMMITTER_EMAIL": "tests@robo"}


def clone_project(dest: Path) -> Path:
    """A `git clone` of this project's repository (its committed files: .gitignore, .dvcignore,
    dvc.yaml, the code DVC hashes): what a user gets. DVC workflow tests run on it, shrunk only
    through parameters."""
    subprocess.run(["git", "clone", "-q", str(ROOT), str(dest)], check=True, capture_output=True)
    return dest


def git(repo: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], cwd=repo, env={**os.environ, **GIT_ENV}, check=True, capture_output=True,
                          text=True)


def _pipeline_outputs(folder: str, names: list[str]) -> set[str]:
    here = Path(folder)
    if here.parent == ROOT / "pipelines":
        return {n for n in names if n == "data"}
    if here.name == ".dvc":
        return {n for n in names if n in ("cache", "tmp")}
    return set()


def copy_project(dest: Path) -> Path:
    """conf/, params.yaml, dvc.yaml and pipelines/ of this project in a fresh folder: enough for
    stages run through the CLI (DVC workflows use clone_project)."""
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copytree(ROOT / "conf", dest / "conf")
    for name in ("params.yaml", "dvc.yaml"):
        if (ROOT / name).exists():
            shutil.copy(ROOT / name, dest / name)
    if (ROOT / "pipelines").is_dir():
        # not what a pipeline has produced here (its data/, its DVC cache): only what git holds
        shutil.copytree(ROOT / "pipelines", dest / "pipelines", ignore=_pipeline_outputs)
    return dest


def robo_cmd(*args: str) -> list[str]:
    return [sys.executable, "-m", "robo", *args]


def robo(*args: str, cwd: Path, env: dict | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the real `robo` CLI in a subprocess; returns the completed process (text output)."""
    full_env = {**os.environ, **(env or {})}
    full_env.pop("ROBO_PROJECT", None)
    return subprocess.run(robo_cmd(*args), cwd=cwd, env=full_env, capture_output=True, text=True, timeout=timeout)


def dvc(repo: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run the real `dvc` CLI of this environment in `repo` (text output); assert success unless told not to."""
    bindir = str(Path(sys.executable).parent)
    env = {**os.environ, "PATH": bindir + os.pathsep + os.environ.get("PATH", ""), "DVC_NO_ANALYTICS": "1"}
    out = subprocess.run([sys.executable, "-m", "dvc", *args], cwd=repo, env=env, capture_output=True, text=True,
                         timeout=1500)
    if check:
        assert out.returncode == 0, f"dvc {' '.join(args)} failed:\n{out.stdout[-4000:]}\n{out.stderr[-4000:]}"
    return out


def wait_for_queue(repo: Path, expect: int, timeout: float = 1200) -> None:
    """Wait until DVC's experiment queue has nothing queued or running; assert `expect` successes."""
    import re
    import time

    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            status = dvc(repo, "queue", "status").stdout
            if not re.search(r"\b(Queued|Running)\b", status):
                break
            time.sleep(5)
    finally:
        # the workers outlive an empty queue for a while; left running they slow every later test
        dvc(repo, "queue", "stop", "--kill", check=False)
    assert "Failed" not in status and status.count("Success") == expect, status
