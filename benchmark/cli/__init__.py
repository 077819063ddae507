"""The `shieldbench` command line: one small module per group of commands, assembled here."""

from __future__ import annotations

import typer

from benchmark.cli import perf, run, scenes, stats

app = typer.Typer(add_completion=False, no_args_is_help=False, invoke_without_command=True,
                  help="Benchmark suite for robot safety shields (Newton + Warp).")
app.add_typer(perf.perf_app, name="perf")
run.register(app)
scenes.register(app)
stats.register(app)

__all__ = ["app"]
