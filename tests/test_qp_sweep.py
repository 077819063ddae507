"""The QP layer's tuning sweep (benchmark/qp_sweep.py): the best setting's definition, and an interrupted sweep
keeps its rows and continues."""

from __future__ import annotations

from benchmark import qp_sweep


def _row(policy, xi, di, ds, collisions, tps=0.0, adjust=0.1):
    return {"policy": policy, "damping": xi, "influence_distance": di, "safety_distance": ds, "episodes": 10,
            "collision_share": collisions, "targets_per_second": tps, "adjustment_rate": adjust,
            "infeasible_share": 0.0}


def test_best_is_fewest_collision_episodes_then_target_points():
    rows = [_row("random", 1.0, 0.2, 0.01, 0.5), _row("scripted_reach", 1.0, 0.2, 0.01, 0.2, tps=0.5),
            _row("random", 0.5, 0.5, 0.01, 0.0), _row("scripted_reach", 0.5, 0.5, 0.01, 0.1, tps=0.3),
            _row("random", 0.5, 0.3, 0.01, 0.1), _row("scripted_reach", 0.5, 0.3, 0.01, 0.0, tps=0.4),
            _row("random", 2.0, 0.5, 0.03, 0.0)]  # incomplete: no scripted row, left out
    best = qp_sweep.best(rows)
    assert (best["damping"], best["influence_distance"]) == (0.5, 0.3)  # 1 collision episode each, more targets/s
    assert best["collision_episodes"] == 1 and best["episodes"] == 20
    assert qp_sweep.old_default(rows)["collision_episodes"] == 7
    assert len(qp_sweep.summarise(rows)) == 3
    assert all(s.safety_distance < s.influence_distance for s in qp_sweep.grid((1.0,), (0.02, 0.2), (0.01, 0.03)))


def test_an_interrupted_sweep_continues(tmp_path, monkeypatch):
    settings = qp_sweep.grid((1.0,), (0.2,), (0.01, 0.03))
    calls = []
    real = qp_sweep.run_setting

    def counted(*args, **kwargs):
        calls.append(args[1:3])
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(qp_sweep, "run_setting", counted)
    sizes = dict(episodes=2, worlds=2, episode_seconds=0.5)
    try:
        qp_sweep.sweep("one_iiwa", settings, tmp_path, **sizes)
    except KeyboardInterrupt:
        pass
    assert len(qp_sweep.read(tmp_path / "one_iiwa.csv")) == 2  # the finished rows are kept
    calls.clear()
    monkeypatch.setattr(qp_sweep, "run_setting", real)
    rows = qp_sweep.sweep("one_iiwa", settings, tmp_path, **sizes)
    assert len(rows) == 4 and len({qp_sweep._key(r) for r in rows}) == 4
    png = qp_sweep.plot(rows, "one_iiwa", tmp_path / "one_iiwa.png")
    assert png.stat().st_size > 1000


def test_cli_perf_qp_and_sweep_input(tmp_path):
    import json

    from typer.testing import CliRunner

    from benchmark.cli import app

    cli = CliRunner()
    out = tmp_path / "qp.json"
    result = cli.invoke(app, ["perf", "qp", "--worlds", "1,4", "--seconds", "0.05", "--repeats", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    rows = json.loads(out.read_text())["rows"]
    assert {(r["worlds"], r["solver"]) for r in rows} == {(1, "batched"), (1, "daqp"), (4, "batched"), (4, "daqp")}
    assert all(r["decisions_per_s"] > 0 for r in rows)
    bad = cli.invoke(app, ["qp-sweep", "--scene", "nowhere"])
    assert bad.exit_code == 2 and "unknown scene" in bad.output
    bad = cli.invoke(app, ["qp-sweep", "--scene", "one_iiwa", "--dampings", "x", "--out", str(tmp_path)])
    assert bad.exit_code == 2 and "--dampings" in bad.output
    bad = cli.invoke(app, ["perf", "qp", "--solvers", "magic"])
    assert bad.exit_code == 2 and "--solvers" in bad.output
