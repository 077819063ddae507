"""`shieldbench perf ...`: throughput of the shields' kernels and environments, with peers in the same run."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.table import Table

from benchmark.cli.common import check_scene, console, fail, parse_dtype, parse_ints

perf_app = typer.Typer(add_completion=False, help="Throughput of the shields' kernels.")


@perf_app.command("kinematic")
def perf_kinematic(
    worlds: str = typer.Option("1,64,4096,65536", help="comma-separated world counts (x 7 iiwa joints)"),
    device: str = typer.Option("cpu", help="Warp device: cpu, cuda, cuda:0, ..."),
    dt: float = typer.Option(0.1, help="time between decisions in seconds"),
    dtype: str = typer.Option("float32", help="float32 or float64"),
    seconds: float = typer.Option(0.5, help="minimum timed seconds per world count"),
    peer: bool = typer.Option(True, help="measure klimits in the same run (needs the peers extra)"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Joint-bounds per second of the kinematic shield, with klimits as the peer."""
    from benchmark import machine
    from benchmark.perf import kinematic

    rows, peer_rate = kinematic.run(parse_ints(worlds), device, dt, parse_dtype(dtype), seconds, peer)
    where = machine.describe(device)
    table = Table(title=f"Kinematic shield bounds, iiwa7, dt {dt} s, {dtype}\n{where}")
    for col in ("worlds", "joints", "joint-bounds/s", "per call", "x klimits"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r.worlds), str(r.worlds * 7), f"{r.joint_bounds_per_s:.3g}",
                      f"{r.seconds_per_call * 1e6:.1f} us",
                      "-" if r.ratio_to_klimits is None else f"{r.ratio_to_klimits:.1f}")
    console.print(table)
    console.print("klimits (one thread, one 7-joint call per state): "
                  + ("not installed (pip install '.[peers]')" if peer_rate is None
                     else f"{peer_rate:.3g} joint-bounds/s"))
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "dt": dt, "dtype": dtype, "klimits": peer_rate,
                                   "rows": [r.__dict__ for r in rows]}, indent=2))


@perf_app.command("distance")
def perf_distance(
    scene: str = typer.Option("three_iiwas", help="scene name"),
    worlds: str = typer.Option("1,64,4096", help="comma-separated world counts"),
    samples: int = typer.Option(30, min=1, help="sample poses per world (a braking rollout checks ~30)"),
    device: str = typer.Option("cpu", help="Warp device"),
    seconds: float = typer.Option(0.5, help="minimum timed seconds per measurement"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """FK and capsule pair-distance evaluations per second, and world-checks per second, for one scene."""
    from benchmark import machine
    from benchmark.perf import distance

    check_scene(scene)
    rows, counts = distance.run(scene, parse_ints(worlds), samples, device, seconds)
    where = machine.describe(device)
    table = Table(title=f"Distances, {scene} ({counts['self']} self + {counts['static']} static capsule pairs), "
                        f"S = {samples} samples per world\n{where}")
    for col in ("worlds", "poses", "FK poses/s", "pair evaluations/s", "world-checks/s"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r.worlds), str(r.worlds * r.samples), f"{r.fk_per_s:.3g}",
                      f"{r.pair_evaluations_per_s:.3g}", f"{r.world_checks_per_s:.3g}")
    console.print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "scene": scene, "pairs": counts,
                                   "rows": [r.__dict__ for r in rows]}, indent=2))


@perf_app.command("braking")
def perf_braking(
    scene: str = typer.Option("three_iiwas", help="scene name"),
    worlds: str = typer.Option("1,64,4096", help="comma-separated world counts"),
    device: str = typer.Option("cpu", help="Warp device"),
    seconds: float = typer.Option(1.0, help="minimum timed seconds per world count"),
    torque_check: bool = typer.Option(False, help="also check torques (inverse dynamics of the setpoints)"),
    certified: bool = typer.Option(True, "--certified/--sampled",
                                   help="the certified check (the default: a lower bound on every checked pair's "
                                        "distance over each whole interval, BrakingConfig.certified) or the "
                                        "sampled check only"),
    peer: bool = typer.Option(True, help="time the thesis-style PyBullet check in the same run"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Shielded decisions per second and the real-time ratio (Table 4.6), with PyBullet as the peer."""
    from benchmark import machine
    from benchmark.perf import braking

    check_scene(scene)
    rows = braking.run(scene, parse_ints(worlds), device, seconds, torque_check=torque_check, certified=certified)
    peer_result = braking.pybullet_peer(scene, torque_check=torque_check) if peer else None
    where = machine.describe(device)
    table = Table(title=f"Braking shield, {scene}, torque check {'on' if torque_check else 'off'}"
                        f", {'certified' if certified else 'sampled'} check\n{where}")
    for col in ("worlds", "decisions/s", "per call", "real-time ratio per world", "x PyBullet"):
        table.add_column(col, justify="right")
    for r in rows:
        ratio = "-" if peer_result is None else f"{peer_result['seconds_per_decision'] * r.decisions_per_s:.0f}"
        table.add_row(str(r.worlds), f"{r.decisions_per_s:.3g}", f"{r.seconds_per_call * 1e3:.2f} ms",
                      f"{r.real_time_ratio:.2%}", ratio)
    console.print(table)
    if peer_result is None:
        console.print("PyBullet peer: not measured (pybullet missing, or no PyBullet model for this scene)")
    else:
        console.print(f"PyBullet peer (DIRECT, meshes, getClosestPoints per pair, one world at a time): "
                      f"{peer_result['seconds_per_decision'] * 1e3:.1f} ms per decision "
                      f"({peer_result['pairs']} pairs x {peer_result['mean_samples']:.1f} samples), real-time ratio "
                      f"{peer_result['seconds_per_decision'] / 0.1:.0%}; thesis Table 4.6: 12.0 % (one iiwa, "
                      f"collision checks), 30.4 % (ARMAR-6)")
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "scene": scene, "torque_check": torque_check,
                                   "peer": peer_result, "rows": [r.__dict__ for r in rows]}, indent=2))


@perf_app.command("env")
def perf_env(
    scene: str = typer.Option("one_iiwa", help="scene name"),
    shield: str = typer.Option("kinematic", help="shield name: none, kinematic, braking"),
    worlds: str = typer.Option("1,64,4096", help="comma-separated world counts"),
    device: str = typer.Option("cpu", help="Warp device"),
    task: str = typer.Option("reach", help="reach or velocity"),
    fidelity: str = typer.Option("kinematic", help="kinematic or dynamic"),
    seconds: float = typer.Option(1.0, help="minimum timed seconds per measurement"),
):
    """Environment steps per second, without and with policy inference."""
    from benchmark import machine
    from benchmark.perf import env as perf

    check_scene(scene)
    rows = perf.run(scene, shield, parse_ints(worlds), device, seconds, task, fidelity)
    table = Table(title=f"Environment {scene}, task {task}, shield {shield}, fidelity {fidelity}\n"
                        f"{machine.describe(device)}")
    for col in ("worlds", "steps/s", "steps/s +inference"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(str(r.worlds), f"{r.steps_per_s:.3g}", f"{r.steps_per_s_with_inference:.3g}")
    console.print(table)



@perf_app.command("learned-backup")
def perf_learned_backup(
    scenes: str = typer.Option("space,ball,human", help="comma-separated scenes with moving obstacles"),
    horizons: str = typer.Option("0,5,20", help="comma-separated horizons N (backup steps after the candidate)"),
    worlds: str = typer.Option("1", help="comma-separated world counts"),
    inference: str = typer.Option("torch", help="comma-separated backup-policy inferences: torch (the TorchScript "
                                                "module), warp (its network in Warp kernels)"),
    rollout: str = typer.Option("fused", help="comma-separated rollouts: loop (a Python loop of batched launches "
                                              "over the N + 1 steps), fused (one launch)"),
    repeats: int = typer.Option(1, help="measurements per row, the inferences and rollouts in turn (median and "
                                        "range)"),
    device: str = typer.Option("cpu", help="Warp and torch device"),
    seconds: float = typer.Option(1.0, help="minimum timed seconds per measurement"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """The learned-backup shield's computation time over trajectory time per world (thesis Table 4.10)."""
    from benchmark import machine
    from benchmark.agents.backup import INFERENCE
    from benchmark.perf import learned_backup as perf
    from shields.learned_backup import ROLLOUTS

    inferences = [x.strip() for x in inference.split(",") if x.strip()]
    if not inferences or any(x not in INFERENCE for x in inferences):
        fail(f"--inference: expected comma-separated {', '.join(INFERENCE)}, got {inference!r}")
    rollouts = [x.strip() for x in rollout.split(",") if x.strip()]
    if not rollouts or any(x not in ROLLOUTS for x in rollouts):
        fail(f"--rollout: expected comma-separated {', '.join(ROLLOUTS)}, got {rollout!r}")
    if repeats < 1:
        fail(f"--repeats: expected a positive integer, got {repeats}")
    rows = []
    for scene in scenes.split(","):
        check_scene(scene)
        rows += perf.run(scene, _horizons(horizons), parse_ints(worlds), device, seconds,
                         inference=tuple(dict.fromkeys(inferences)), repeats=repeats,
                         rollout=tuple(dict.fromkeys(rollouts)))
    where = machine.describe(device)
    table = Table(title=f"Learned-backup shield, random task agent: computation time / trajectory time per world\n"
                        f"{where}")
    for col in ("scene", "N", "worlds", "inference", "rollout", "ms per decision", "range (ms)",
                "real-time ratio per world"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(r.scene, str(r.horizon), str(r.worlds), r.inference, r.rollout,
                      f"{r.seconds_per_decision * 1e3:.2f}",
                      f"{r.seconds_min * 1e3:.2f}-{r.seconds_max * 1e3:.2f}", f"{100 * r.real_time_ratio:.3g} %")
    console.print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "rows": [r.__dict__ for r in rows]}, indent=2) + "\n")


@perf_app.command("risk")
def perf_risk(
    scenes: str = typer.Option("space,ball,human", help="comma-separated scenes with moving obstacles"),
    methods: str = typer.Option("A,B1,B2a,B2b,kinematic,learned_backup",
                                help="risk variants and peers (kinematic: the mapping only; learned_backup: N = 20)"),
    worlds: str = typer.Option("1", help="comma-separated world counts"),
    device: str = typer.Option("cpu", help="Warp and torch device"),
    seconds: float = typer.Option(1.0, help="minimum timed seconds per row"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
    markdown: Path = typer.Option(None, help="also write Table 5.4 beside the thesis (one-world rows) to this file"),
    gpu_report: list[Path] = typer.Option(None, help="gpu_suite JSON reports with its risk part (repeatable): their "
                                                     "per-world GPU figures go into --markdown's table too"),
):
    """The risk shield's computation time over trajectory time per world (thesis Table 5.4), with peers."""
    from benchmark import machine
    from benchmark.perf import risk as perf
    from benchmark.risk import VARIANTS

    names = [x.strip() for x in methods.split(",") if x.strip()]
    bad = [x for x in names if x not in (*VARIANTS, *perf.PEERS)]
    if not names or bad:
        fail(f"--methods: unknown {', '.join(bad) or 'none given'}; valid: {', '.join((*VARIANTS, *perf.PEERS))}")
    missing = [str(p) for p in gpu_report or () if not p.is_file()]
    if missing:
        fail(f"--gpu-report: no such file {', '.join(missing)}")
    rows = []
    for scene in scenes.split(","):
        check_scene(scene)
        rows += perf.run(scene, names, parse_ints(worlds), device, seconds)
    where = machine.describe(device)
    table = Table(title=f"Risk shield, random task agent: computation time / trajectory time per world\n{where}")
    for col in ("scene", "method", "worlds", "ms per decision", "real-time ratio per world"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(r.scene, r.method, str(r.worlds), f"{r.seconds_per_decision * 1e3:.3f}",
                      f"{100 * r.real_time_ratio:.3g} %")
    console.print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "rows": [r.__dict__ for r in rows]}, indent=2) + "\n")
    if markdown is not None:
        from benchmark.risk.study import markdown_table_5_4

        markdown.parent.mkdir(parents=True, exist_ok=True)
        markdown.write_text(markdown_table_5_4([r for r in rows if r.worlds == 1], where, gpu_report or ()))


def _horizons(text: str) -> list[int]:
    """Comma-separated horizons N >= 0 (N = 0: only the candidate step is checked)."""
    try:
        values = [int(x) for x in text.split(",")]
    except ValueError:
        values = [-1]
    if any(v < 0 for v in values):
        raise typer.BadParameter(f"expected integers >= 0, got {text!r}", param_hint="--horizons")
    return values


@perf_app.command("qp")
def perf_qp(
    scene: str = typer.Option("one_iiwa", help="scene name"),
    worlds: str = typer.Option("1,64,1024", help="comma-separated world counts"),
    device: str = typer.Option("cpu", help="Warp and torch device (cpu, cuda, ...)"),
    solvers: str = typer.Option("batched,daqp", help="comma-separated: batched (the device solver), daqp (the "
                                                     "per-world host path, the peer)"),
    repeats: int = typer.Option(3, min=1, help="measurements per row, the solvers in turn (median and range)"),
    seconds: float = typer.Option(0.5, help="minimum timed seconds per measurement"),
    out: Path = typer.Option(None, help="also write the figures to this JSON file"),
):
    """Decisions per second of the QP safety layer: batched on the device vs per-world daqp, same states."""
    from benchmark import machine
    from benchmark.perf import qp as perf

    check_scene(scene)
    names = [s.strip() for s in solvers.split(",") if s.strip()]
    if not names or any(s not in ("batched", "daqp", "osqp") for s in names):
        fail(f"--solvers: expected comma-separated batched, daqp, osqp, got {solvers!r}")
    rows = perf.run(scene, parse_ints(worlds), device, seconds, repeats, tuple(dict.fromkeys(names)))
    where = machine.describe(device)
    table = Table(title=f"QP safety layer, {scene}, random agent's states\n{where}")
    for col in ("worlds", "solver", "decisions/s", "ms per call", "range (ms)", "active rows", "infeasible",
                "x daqp"):
        table.add_column(col, justify="right")
    peer = {r.worlds: r.decisions_per_s for r in rows if r.solver == "daqp"}
    for r in rows:
        table.add_row(str(r.worlds), r.solver, f"{r.decisions_per_s:.3g}", f"{r.seconds_per_call * 1e3:.2f}",
                      f"{r.seconds_min * 1e3:.2f}-{r.seconds_max * 1e3:.2f}", f"{r.active_rows:.1f}",
                      f"{r.infeasible_share:.1%}",
                      f"{r.decisions_per_s / peer[r.worlds]:.2f}" if r.worlds in peer else "-")
    console.print(table)
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"machine": where, "scene": scene, "rows": [r.__dict__ for r in rows]}, indent=2)
                       + "\n")
