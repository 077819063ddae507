"""The `shieldbench` command line: one small module per group of commands, assembled here."""

from __future__ import annotations

import typer

from benchmark.cli import perf, risk, run, scenes, stats, train

app = typer.Typer(add_completion=False, no_args_is_help=False, invoke_without_command=True,
                  help="Benchmark suite for robot safety shields (Newton + Warp). Without a command: the default "
                       "suite on the CPU (4 static scenes x shields none, kinematic, qp, braking x policies "
                       "random, scripted_reach; 32 episodes of 8 s per row), written to a new folder "
                       "results/suite/<UTC date and time>/ (nothing is deleted), then its leaderboard.")
app.add_typer(perf.perf_app, name="perf")
app.add_typer(risk.risk_app, name="risk")
run.register(app)
scenes.register(app)
stats.register(app)
train.register(app, perf.perf_app)

__all__ = ["app"]
