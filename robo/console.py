"""Terminal output: one rich console, progress bars that go quiet with --quiet, summary tables."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table
from rich.text import Text

console = Console(stderr=True, highlight=False)
_quiet = False


def set_quiet(quiet: bool) -> None:
    global _quiet
    _quiet = quiet
    console.quiet = quiet


def is_quiet() -> bool:
    return _quiet


class _InfoColumn(ProgressColumn):
    """Free text a loop updates, e.g. `p.update(task, info="312 frames/s, queue 3/64")`."""

    def render(self, task: Any) -> Text:
        return Text(str(task.fields.get("info", "")))


def progress(transient: bool = False) -> Progress:
    """A rich Progress for long loops; silent under --quiet."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        _InfoColumn(),
        console=console,
        transient=transient,
        disable=_quiet,
    )


def summary(title: str, figures: Mapping[str, Any]) -> None:
    """Print the end-of-stage table of figures (stdout, so it can be captured)."""
    if _quiet or not figures:
        return
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key, value in figures.items():
        table.add_row(str(key), f"{value:.4g}" if isinstance(value, float) else str(value))
    Console(file=sys.stdout, highlight=False).print(table)


def error(message: str) -> None:
    """One line, red, on stderr — shown even under --quiet."""
    from rich.markup import escape

    Console(stderr=True, highlight=False, soft_wrap=True).print(f"[bold red]error:[/] {escape(message)}")


def warn(message: str) -> None:
    """One line, yellow, on stderr (not wrapped, so logs and tests can grep it); silent under --quiet."""
    from rich.markup import escape

    console.print(f"[yellow]{escape(message)}[/]", soft_wrap=True)
