"""What every command module shares: the console, option parsers, progress bars, name checks."""

from __future__ import annotations

import numpy as np
import typer
import warp as wp
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

console = Console(width=None if Console().is_terminal else 120)
wp.config.quiet = True  # the CLI prints its own summary of the machine


def parse_ints(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise typer.BadParameter(f"expected comma-separated integers, got {text!r}") from None
    if not values or min(values) < 1:
        raise typer.BadParameter(f"expected positive integers, got {text!r}")
    return values


def parse_dtype(name: str):
    if name not in ("float32", "float64"):
        raise typer.BadParameter(f"dtype must be float32 or float64, got {name!r}")
    return np.dtype(name)


def progress_bar() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeRemainingColumn(), console=console, transient=True)


def check_scene(name: str):
    import scenes

    if name not in scenes.names():
        raise typer.BadParameter(f"unknown scene {name!r}; valid scenes: {', '.join(scenes.names())}")


def parse_names(text: str, valid, what: str) -> list[str]:
    chosen = [x for x in text.split(",") if x]
    for n in chosen:
        if n not in valid:
            raise typer.BadParameter(f"unknown {what} {n!r}; valid: {', '.join(valid)}")
    return chosen
