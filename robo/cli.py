"""The `robo` command: one Typer command per stage plus `robo compose`.

    robo train policy=act train.steps=200        compose conf/ with overrides, run the stage
    robo train --cfg policy=act                  print the resolved config and exit
    robo train --params params.yaml              read an already-composed file (how DVC calls it)
    robo train -m train.seed=0,1,2 policy=act,diffusion   one process per job (Hydra sweep)
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Optional

import typer

from robo.console import console, error, set_quiet, summary
from robo.errors import RoboError
from stages import stages

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    rich_markup_mode=None,
    pretty_exceptions_enable=False,
    help="robo: declarative robot-learning stages over one Hydra config (conf/), a DVC DAG and MLflow.",
)

OVERRIDES = typer.Argument(None, help="Hydra overrides, e.g. policy=act train.steps=200", show_default=False)


def _fail(exc: BaseException) -> None:
    if isinstance(exc, RoboError):
        error(str(exc))
        raise typer.Exit(exc.exit_code)
    if isinstance(exc, KeyboardInterrupt):
        error("interrupted")
        raise typer.Exit(130)
    if os.environ.get("ROBO_DEBUG"):
        raise exc
    first = str(exc).splitlines()[0] if str(exc) else ""
    error(f"internal error: {type(exc).__name__}: {first} (set ROBO_DEBUG=1 for the traceback)")
    raise typer.Exit(1)


def load_config(overrides: list[str], params: Optional[Path]) -> Any:
    """Compose (or read --params), then validate against the schemas."""
    from robo.config.compose import compose, load_params
    from robo.config.validate import validate

    cfg = load_params(params, overrides) if params is not None else compose(overrides)
    return validate(cfg)


def _stage_command(name: str, stage):
    def command(
        overrides: Optional[list[str]] = OVERRIDES,
        cfg: bool = typer.Option(False, "--cfg", help="Print the resolved config as YAML and exit."),
        params: Optional[Path] = typer.Option(
            None, "--params", help="Read this already-composed parameter file instead of composing conf/."
        ),
        multirun: bool = typer.Option(
            False, "-m", "--multirun", help="Sweep: a,b,c values and ranges; each job runs as its own process."
        ),
        quiet: bool = typer.Option(False, "-q", "--quiet", help="Only errors."),
    ) -> None:
        from omegaconf import OmegaConf

        from robo.project import find_root

        set_quiet(quiet)
        overrides = list(overrides or [])
        if stage.actions and overrides and "=" not in overrides[0]:
            if overrides[0] not in stage.actions:
                error(f"robo {name}: unknown action {overrides[0]!r} (one of: {', '.join(stage.actions)})")
                raise typer.Exit(2)
            overrides[0] = f"{name}.action={overrides[0]}"
        try:
            if params is not None:
                params = params.resolve()
            root = find_root()
            if multirun:
                from robo.config.sweep import multirun as sweep

                raise typer.Exit(sweep(name, overrides, root, quiet=quiet, params=params))
            config = load_config(overrides, params)
            if cfg:
                sys.stdout.write(OmegaConf.to_yaml(config))
                return
            os.chdir(root)
            figures = stage.execute(config, root)
        except (typer.Exit, typer.Abort):
            raise
        except BaseException as exc:  # noqa: BLE001 - every failure becomes one line and an exit code
            _fail(exc)
        summary(f"robo {name}", figures)

    command.__doc__ = stage.help
    app.command(name, help=stage.help, short_help=stage.help, cls=_with_parameters(stage))(command)


def _with_parameters(stage):
    """A command class whose --help ends with the reference of every parameter the stage reads,
    composed from conf/ only when help is asked for (outside a project: a pointer instead)."""
    from typer.core import TyperCommand

    class StageCommand(TyperCommand):
        def format_epilog(self, ctx, formatter) -> None:
            from robo.config.docs import parameters
            from robo.project import find_root

            try:
                text = parameters(list(stage.params), find_root())
            except RoboError as exc:
                text = f"Parameters: run inside a robo project to list them ({exc})"
            formatter.write("\n" + text + "\n")

    return StageCommand


for _name, _stage in stages().items():
    _stage_command(_name, _stage)


def _write_or_check(target: Path, text: str, check: bool, stale: str) -> None:
    """Write a generated file, or with --check fail when the committed one differs."""
    if check:
        if not target.is_file() or target.read_text() != text:
            raise RoboError(f"{target} {stale}")
        console.print(f"{target} is up to date")
        return
    from robo import atomic

    atomic.write_text(target, text)
    console.print(f"wrote {target}")


@app.command("compose")
def compose_command(
    overrides: Optional[list[str]] = OVERRIDES,
    check: bool = typer.Option(False, "--check", help="Exit non-zero when params.yaml differs from conf/."),
    output: Path = typer.Option(Path("params.yaml"), "--output", "-o", help="File to write, relative to the project."),
) -> None:
    """Write params.yaml from conf/ exactly as `dvc exp run` composes it."""
    import tempfile

    from robo.config.compose import write_params
    from robo.config.validate import validate
    from robo.project import find_root

    try:
        root = find_root()
        target = output if output.is_absolute() else root / output
        with tempfile.TemporaryDirectory() as tmp:
            fresh = Path(tmp) / "params.yaml"
            write_params(fresh, list(overrides or []), root)
            from omegaconf import OmegaConf

            from robo.config.validate import check_deployed

            validate(OmegaConf.load(fresh))
            check_deployed(OmegaConf.load(fresh), str(output))
            text = fresh.read_text()
        _write_or_check(target, text, check, "is stale against conf/: run `robo compose` and commit it")
    except (typer.Exit, typer.Abort):
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line and an exit code
        _fail(exc)


@app.command("pipeline")
def pipeline_command(
    name: str = typer.Argument(..., help="Pipeline folder under pipelines/, e.g. pick_place."),
    check: bool = typer.Option(False, "--check", help="Exit non-zero when the file is out of date."),
) -> None:
    """Write pipelines/NAME/dvc.yaml from the top-level dvc.yaml and make the folder its own DVC project."""
    from robo.config.pipelines import init_project, project_problems, render
    from robo.project import find_root

    try:
        root = find_root()
        target = root / "pipelines" / name / "dvc.yaml"
        text = render(root, name)
        if check and (problems := project_problems(root, name)):
            error(f"{problems[0]}: run `robo pipeline {name}`")
            raise typer.Exit(1)
        if not check:
            init_project(root, name)
        _write_or_check(target, text, check, f"is out of date with dvc.yaml: run `robo pipeline {name}`")
    except (typer.Exit, typer.Abort):
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line and an exit code
        _fail(exc)


@app.command("lineage")
def lineage_command(
    path: Path = typer.Argument(..., help="An artefact DVC tracks, e.g. reports/eval/diffusion/metrics.json."),
    overrides: Optional[list[str]] = typer.Argument(None, help="Tracking overrides, e.g. tracking=server "
                                                    "tracking.uri=http://host:5000", show_default=False),
    as_json: bool = typer.Option(False, "--json", help="Print the chain as JSON."),
) -> None:
    """Print the chain that produced an artefact: its stage, the checkpoint, the dataset, ... back to
    calibration, from the committed dvc.lock and each step's MLflow run (matched by DVC hashes)."""
    import json as _json

    from robo import lineage, tracking
    from robo.config.compose import compose
    from robo.project import find_root

    try:
        target = path.resolve()
        root = find_root()
        cfg = compose(list(overrides or []), root)
        uri = cfg.tracking.uri or tracking.store_uri(root)
        runs = lineage.mlflow_runs(uri, cfg.tracking.experiment) if cfg.tracking.enabled else []
        chain = lineage.trace(root, target, runs)
    except (typer.Exit, typer.Abort):
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line and an exit code
        _fail(exc)
    if as_json:
        sys.stdout.write(_json.dumps([vars(step) for step in chain], indent=1) + "\n")
        return
    lineage.show(chain, uri)


@app.command("view")
def view_command(
    path: Path = typer.Argument(..., help="A LeRobot v3.0 dataset folder or an evaluation folder (robo eval's)."),
    output: Optional[Path] = typer.Option(None, "--output", "-o", help="The .html file to write (default: "
                                          ".robo/views/<path>.html in the project, beside PATH outside one)."),
    episodes: int = typer.Option(50, "--episodes", help="Dataset pages: how many episodes get videos and plots."),
    validation: Optional[Path] = typer.Option(None, "--validation", help="Dataset pages: the robo validate report "
                                              "to show (default: the project's that names this dataset)."),
) -> None:
    """Write one static HTML page for a dataset (episodes, videos, state and action plots, tasks,
    validation) or an evaluation (metrics, overlay, rollout videos); it opens from file://, offline."""
    from robo.view import view

    try:
        out = view(path, output, episodes, validation)
    except (typer.Exit, typer.Abort):
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line and an exit code
        _fail(exc)
    console.print(f"wrote {out}\nopen {out.resolve().as_uri()}")


@app.command("docs")
def docs_command(
    check: bool = typer.Option(False, "--check", help="Exit non-zero when a generated page is stale or a quoted "
                               "figure disagrees with its source."),
) -> None:
    """Write the docs site's generated pages: each stage's and option's parameter reference (the source
    of `robo <stage> --help`) under docs/reference/, each pipeline's committed results under docs/results/.
    --check also checks each figure the README and docs quote against its file (docs/quoted.yaml)."""
    from robo import site
    from robo.project import find_root

    try:
        root = find_root()
        pages = site.generate(root)
        if check:
            if changed := site.stale(root, pages):
                raise RoboError(f"{changed[0]} is stale ({len(changed)} generated file(s) differ): run `robo docs` "
                                "and commit docs/")
            if problems := site.quoted_figures(root):
                raise RoboError(f"{problems[0]} ({len(problems)} quoted-figure problem(s))")
            console.print(f"docs: {len(pages)} generated files up to date; every quoted figure matches its source")
            return
        changed = site.write(root, pages)
    except (typer.Exit, typer.Abort):
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line and an exit code
        _fail(exc)
    console.print(f"docs: {len(changed)} of {len(pages)} generated files written")


@app.command("doctor")
def doctor_command(
    overrides: Optional[list[str]] = typer.Argument(None, help="The configured pipeline's overrides, e.g. "
                                                    "env=metaworld tracking=server", show_default=False),
    params: Optional[Path] = typer.Option(None, "--params", help="Check the pipeline of this composed file "
                                          "(e.g. pipelines/pick_place/params.yaml) instead of conf/."),
    as_json: bool = typer.Option(False, "--json", help="Print the checks as JSON."),
) -> None:
    """Print robo's, Python's and the key packages' versions against the lock, torch's build, MuJoCo's
    rendering, and whether what the configured pipeline needs is there; paste it into a bug report.
    Exits 1 when something it needs is missing, naming the command that fixes it."""
    from robo.doctor import doctor, show

    try:
        try:
            cfg = load_config(list(overrides or []), params.resolve() if params else None)
        except RoboError as exc:
            if overrides or params:
                raise
            cfg = None  # outside a project: the machine alone
            error(f"{exc} (checking the machine only)")
        checks = doctor(cfg)
    except (typer.Exit, typer.Abort):
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure becomes one line and an exit code
        _fail(exc)
    show(checks, as_json)
    missing = [c for c in checks if c.status == "missing"]
    for c in missing:
        error(f"{c.item}: {c.value}; fix: {c.fix}")
    if missing:
        raise typer.Exit(1)


def main() -> None:
    from robo import startup

    startup.begin()  # Stage.execute turns the collector back on (robo/startup.py)
    try:
        app()
    finally:
        startup.end()


if __name__ == "__main__":
    main()
