"""What every command module shares: the console, option parsers, progress bars, name checks, and `fail`: bad
input is one line on stderr ("error: ..."), exit code 2, before anything is written."""

from __future__ import annotations

import os
from pathlib import Path
from typing import NoReturn

import numpy as np
import typer
import warp as wp
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

console = Console(width=None if Console().is_terminal else 120)
wp.config.quiet = True  # the CLI prints its own summary of the machine


def fail(message: str) -> NoReturn:
    """Print `error: message` (one line, control characters shown as escapes, no markup) to stderr; exit code 2."""
    from benchmark.leaderboard import clean

    typer.echo(f"error: {clean(message)}", err=True)
    raise typer.Exit(2)


def parse_ints(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        fail(f"expected comma-separated integers, got {text!r}")
    if not values or min(values) < 1:
        fail(f"expected positive integers, got {text!r}")
    return values


def parse_seeds(text: str) -> list[int]:
    """--seeds: comma-separated non-negative integers, each once, at least one."""
    items = [x.strip() for x in text.split(",")]
    if not any(items):
        fail("--seeds: no seed given")
    seeds = []
    for item in items:
        if not item.isascii() or not item.isdigit():
            fail(f"--seeds: {item!r} is not a non-negative integer")
        if int(item) in seeds:
            fail(f"--seeds: seed {int(item)} given twice (a seed counts once)")
        seeds.append(int(item))
    return seeds


def parse_dtype(name: str):
    if name not in ("float32", "float64"):
        fail(f"dtype must be float32 or float64, got {name!r}")
    return np.dtype(name)


def check_device(name: str) -> str:
    """A Warp device this machine has (cpu, cuda, cuda:N), else `fail`."""
    try:
        wp.get_device(name)
    except (ValueError, RuntimeError):  # Warp: an invalid name (ValueError), a device it lacks (RuntimeError)
        cuda = [str(d) for d in wp.get_cuda_devices()] if wp.is_cuda_available() else []
        fail(f"--device: unknown or unavailable Warp device {name!r}; devices here: {', '.join(['cpu', *cuda])}")
    return name


def check_out_dir(out: Path, what: str = "--out") -> Path:
    """`out` is a writable directory, or one that can be created (nothing is created here), else `fail`."""
    out = Path(out)
    if out.exists():
        if not out.is_dir():
            fail(f"{what} {out}: not a directory")
        if not os.access(out, os.W_OK | os.X_OK):
            fail(f"{what} {out}: directory not writable")
        return out
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        fail(f"{what} {out}: cannot be created ({parent} is not a directory)")
    if not os.access(parent, os.W_OK | os.X_OK):
        fail(f"{what} {out}: cannot be created ({parent} is not writable)")
    return out


def progress_bar() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeRemainingColumn(), console=console, transient=True)


def check_scene(name: str):
    import scenes

    if name not in scenes.names():
        fail(f"unknown scene {name!r}; valid scenes: {', '.join(scenes.names())}")


def parse_names(text: str, valid, what: str) -> list[str]:
    """Comma-separated names of `valid`, each once, at least one."""
    chosen = [x.strip() for x in text.split(",") if x.strip()]
    if not chosen:
        fail(f"--{what}: no {what} given; valid: {', '.join(valid)}")
    for i, n in enumerate(chosen):
        if n not in valid:
            fail(f"unknown {what} {n!r}; valid: {', '.join(valid)}")
        if n in chosen[:i]:
            fail(f"--{what}: {what} {n!r} given twice")
    return chosen


def parse_options(items: list[str], what: str) -> dict:
    """NAME=VALUE items into a dict (benchmark.options); a malformed one is `fail`."""
    from benchmark.options import parse_options as parse

    try:
        return parse(items, what)
    except ValueError as err:
        fail(str(err))
