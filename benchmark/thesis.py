"""The thesis' trained-agent tables beside ours: `shieldbench thesis --table 3.1|4.3|4.4|4.5`.

Each row of a table names a configuration (scene, targets, shield, fidelity, what the reward measures) and the
thesis' figures; ours come from the committed policy of that configuration, `results/policies/<name>/policy.pt`
(written by `shieldbench train`, then copied there with `shieldbench thesis --publish RUN`), evaluated on 900 episodes
of 8 s (the thesis' evaluation) through `benchmark.runner` (rows stored under `results/thesis/`, resumable). A row
whose policy is not trained yet says so; nothing is made up.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np

from benchmark import velocity_max

POLICIES_DIR = Path("results/policies")
THESIS_DIR = Path("results/thesis")
EVAL_EPISODES = 900  # Table 4.3: 900 episodes of 8 s
EVAL_SEED = 0


@dataclasses.dataclass(frozen=True)
class Row:
    label: str
    scene: str
    targets: str
    # the thesis' figures (Table 4.3): target points/s in total and per arm, closest distance (cm), adjustment (%)
    total: float
    per_arm: tuple
    closest_cm: float
    adjustment_pct: float
    shield: str = "braking"
    seed: int = 0
    # further training seeds whose agents (when committed) join the row: the variance over seeds (issue 13 asks
    # for three seeds of one iiwa); the row's other figures are those of `seed`
    more_seeds: tuple = ()
    # the folder of `seed`'s agent at the further seeds' training budget, when the row's own agent trained longer:
    # the spread over seeds compares agents of equal env steps, never a longer run against shorter ones
    seed_at_their_budget: str = ""

    @property
    def name(self) -> str:
        """The policy's folder under results/policies/."""
        return self.seed_name(self.seed)

    def seed_name(self, seed: int) -> str:
        return f"{self.scene}-{self.targets}-{self.shield}-s{seed}"


TABLE_4_3 = (
    Row("one iiwa, single target", "one_iiwa", "single", 1.11, (1.11,), 0.88, 1.6, more_seeds=(1, 2),
        seed_at_their_budget="one_iiwa-single-braking-s0-8min"),
    Row("two iiwas, alternating", "two_iiwas", "alternating", 1.05, (0.52, 0.53), 0.65, 2.3),
    Row("two iiwas, simultaneous", "two_iiwas", "simultaneous", 1.31, (0.26, 1.05), 0.62, 3.1),
    Row("three iiwas, alternating", "three_iiwas", "alternating", 0.63, (0.21, 0.21, 0.21), 0.71, 5.1),
    Row("three iiwas, simultaneous", "three_iiwas", "simultaneous", 0.72, (0.56, 0.03, 0.13), 0.72, 17.2),
    Row("ARMAR-6, single target", "armar6", "single", 1.63, (0.79, 0.84), 0.95, 1.7),
    Row("ARMAR-6, alternating", "armar6", "alternating", 1.55, (0.78, 0.77), 0.62, 1.7),
    Row("ARMAR-6, simultaneous", "armar6", "simultaneous", 2.20, (0.98, 1.22), 0.21, 7.0),
    # ours, the same three tasks on ARMAR-6 as the thesis' reference code sets it up (scene armar6_front: the front
    # URDF's joint limits, targets only in a box in front of the robot; results/diagnostics/armar6_target_region.txt),
    # where the rows above draw targets all around the robot with six arm joints free
    Row("ARMAR-6 as in the reference code (armar6_front), single target", "armar6_front", "single", 1.63,
        (0.79, 0.84), 0.95, 1.7),
    Row("ARMAR-6 as in the reference code (armar6_front), alternating", "armar6_front", "alternating", 1.55,
        (0.78, 0.77), 0.62, 1.7),
    Row("ARMAR-6 as in the reference code (armar6_front), simultaneous", "armar6_front", "simultaneous", 2.20,
        (0.98, 1.22), 0.21, 7.0),
)


@dataclasses.dataclass(frozen=True)
class Ablation:
    """A row of Table 4.4 or 4.5: an agent (a committed policy's folder under results/policies/, "random", or None
    while it is not trained yet: `needs` says what training it takes) evaluated with a shield, and the thesis'
    figures: target points/s, episodes with collision (%), and the table's third column (%); None for "-" (a row
    of ours that the thesis has not)."""

    label: str
    scene: str
    targets: str
    agent: str | None
    shield: str
    thesis_targets: float | None
    thesis_collisions_pct: float | None
    thesis_third_pct: float | None
    shield_options: tuple = ()  # ((field, value), ...) of the shield's config
    env_options: tuple = ()  # ((field, value), ...) of EnvConfig
    needs: str = ""


_TORQUE_60 = (("measure_torque", True), ("torque_limit_scale", 0.6))  # Table 4.5: tau_max reduced by 40 %
_TORQUE_CHECK_60 = (("torque_check", True), ("torque_scale", 0.6))
_TORQUE_CHECK_FULL = (("torque_check", True),)  # at tau_max: no setpoints that need more than a drive gives
_ACTUAL = (("fidelity", "dynamic"),)  # "actual values": the robot simulated with its drives, judged as it moves
_UNSHIELDED = "an agent trained with the kinematic shield only (no collision avoidance), reward on the actual " \
              "robot (dynamic fidelity)"
TABLE_4_4 = (  # ARMAR-6, simultaneous targets
    Ablation("random agent, no collision avoidance", "armar6", "simultaneous", "random", "kinematic", 0.01, 75.0,
             None),
    Ablation("trained and evaluated without collision avoidance, actual values", "armar6", "simultaneous",
             "armar6-simultaneous-kinematic-dynamic-s0", "kinematic", 2.32, 64.8, None, env_options=_ACTUAL,
             needs=_UNSHIELDED),
    Ablation("trained without, evaluated with collision avoidance, actual values", "armar6", "simultaneous",
             "armar6-simultaneous-kinematic-dynamic-s0", "braking", 1.86, 0.0, 23.0, env_options=_ACTUAL,
             needs=_UNSHIELDED),
    # ours: the same two rows with an agent whose action noise is bounded to [0.25, 1] and no entropy bonus
    # (scripts/gpu_jobs/2026-12-21-s13.txt); the unbounded agent's std grew from 0.81 to 5.9 and it barely learned
    Ablation("ours, noise bounded: trained and evaluated without collision avoidance, actual values", "armar6",
             "simultaneous", "armar6-simultaneous-kinematic-dynamic-bounded-s0", "kinematic", 2.32, 64.8, None,
             env_options=_ACTUAL, needs=_UNSHIELDED + ", action noise bounded"),
    Ablation("ours, noise bounded: trained without, evaluated with collision avoidance, actual values", "armar6",
             "simultaneous", "armar6-simultaneous-kinematic-dynamic-bounded-s0", "braking", 1.86, 0.0, 23.0,
             env_options=_ACTUAL, needs=_UNSHIELDED + ", action noise bounded"),
    Ablation("trained and evaluated with collision avoidance, actual values", "armar6", "simultaneous",
             "armar6-simultaneous-braking-dynamic-s0", "braking", 2.01, 0.0, 9.1, env_options=_ACTUAL,
             needs="an agent trained behind the braking shield under dynamic fidelity, reward on the actual robot"),
    # ours, not in the thesis: the braking shield checks the setpoints (1 cm safety distance); the actual robot
    # keeps to them only while its drives can give the torques the setpoints need, and a saturated drive lags by
    # up to 19 cm (results/diagnostics/dynamic_tracking_margin.txt). With the torque check at tau_max no candidate
    # that needs more is executed, so the 1 cm covers the actual robot too; this agent never met the check in
    # training
    Ablation("ours: trained with collision avoidance, evaluated with collision avoidance and the torque check "
             "(tau_max), actual values", "armar6", "simultaneous", "armar6-simultaneous-braking-dynamic-s0",
             "braking", None, None, None, shield_options=_TORQUE_CHECK_FULL, env_options=_ACTUAL,
             needs="an agent trained behind the braking shield under dynamic fidelity, reward on the actual robot"),
    Ablation("ours: trained and evaluated with collision avoidance and the torque check (tau_max), actual values",
             "armar6", "simultaneous", "armar6-simultaneous-braking-dynamic-torque-s0", "braking", None, None, None,
             shield_options=_TORQUE_CHECK_FULL, env_options=_ACTUAL,
             needs="an agent trained behind the braking shield with the torque check at tau_max under dynamic "
                   "fidelity, reward on the actual robot (scripts/gpu_jobs/2026-12-22-s20.txt)"),
    Ablation("trained and evaluated with collision avoidance, setpoints", "armar6", "simultaneous",
             "armar6-simultaneous-braking-s0", "braking", 2.20, 0.0, 7.0),
)
TABLE_4_5 = (  # torque limits reduced by 40 %, judged on the setpoints' inverse dynamics
    Ablation("one iiwa: trained and evaluated considering collisions only", "one_iiwa", "single",
             "one_iiwa-single-braking-s0", "braking", 1.11, 0.0, 52.3, env_options=_TORQUE_60),
    Ablation("one iiwa: trained considering collisions, evaluated with the torque check", "one_iiwa", "single",
             "one_iiwa-single-braking-s0", "braking", 1.03, 0.0, 0.0, shield_options=_TORQUE_CHECK_60,
             env_options=_TORQUE_60),
    Ablation("two iiwas, alternating: trained and evaluated considering collisions only", "two_iiwas",
             "alternating", "two_iiwas-alternating-braking-s0", "braking", 1.05, 0.0, 84.3, env_options=_TORQUE_60),
    Ablation("two iiwas, alternating: trained considering collisions, evaluated with the torque check", "two_iiwas",
             "alternating", "two_iiwas-alternating-braking-s0", "braking", 0.77, 0.0, 0.0,
             shield_options=_TORQUE_CHECK_60, env_options=_TORQUE_60),
    # ours, not in the thesis: the agents above are vetoed in most decisions by the torque check they never met in
    # training; an agent trained behind it shows what the check itself costs
    Ablation("ours: one iiwa trained and evaluated with the torque check", "one_iiwa", "single",
             "one_iiwa-single-braking-torque0.6-s0", "braking", None, None, None, shield_options=_TORQUE_CHECK_60,
             env_options=_TORQUE_60, needs="an agent trained behind the torque check at 0.6 tau_max "
             "(`--shield-option torque_check=true --shield-option torque_scale=0.6`)"),
    Ablation("ours: two iiwas, alternating, trained and evaluated with the torque check", "two_iiwas", "alternating",
             "two_iiwas-alternating-braking-torque0.6-s0", "braking", None, None, None,
             shield_options=_TORQUE_CHECK_60, env_options=_TORQUE_60,
             needs="an agent trained behind the torque check at 0.6 tau_max (scripts/gpu_jobs/2026-12-22-s20.txt)"),
)


@dataclasses.dataclass(frozen=True)
class VelocityRow:
    """A row of Table 3.1 (velocity maximisation, one iiwa): a trained agent behind `shield` at `frequency`."""

    label: str
    frequency: int
    shield: str  # "kinematic" (the proposed mapping), "penalty_soft", "penalty_hard"
    thesis_mean_velocity: float
    thesis_max_velocity: float
    thesis_max_position: float
    thesis_violation_pct: float
    seed: int = 0

    @property
    def name(self) -> str:
        return f"one_iiwa-velocity-{self.frequency}hz-{self.shield}-s{self.seed}"


_SHIELD_LABELS = {"kinematic": "proposed mapping", "penalty_soft": "soft penalties", "penalty_hard": "hard penalties"}
TABLE_3_1 = tuple(VelocityRow(f"{hz} Hz, {_SHIELD_LABELS[shield]}", hz, shield, *figures)
                  for hz in (240, 20) for shield, figures in velocity_max.THESIS_TRAINED[hz].items())
VELOCITY_TRAJECTORIES = 1000  # Table 3.1: 1000 trajectories of 5 s
TABLES = {"3.1": TABLE_3_1, "4.3": TABLE_4_3, "4.4": TABLE_4_4, "4.5": TABLE_4_5}
THIRD_COLUMN = {"4.4": ("action adjustment rate", "adjustment_rate"),
                "4.5": ("episodes with torque violations", "torque_violation")}


def policy_file(row: Row, root: Path = POLICIES_DIR) -> Path:
    return root / row.name / "policy.pt"


def policy_name(env: dict) -> str:
    """A policy's folder under results/policies/ from its environment config: scene, target mode (reach) or task
    and decision frequency (velocity, Table 3.1 trains at 240 and 20 Hz), shield, seed."""
    if env["task"] == "backup":  # the learned backup of a moving-obstacle scene (benchmark.agents.backup)
        return f"{env['scene']}-backup-s{env['seed']}"
    what = env["targets"] if env["task"] == "reach" else f"{env['task']}-{round(1 / env['dt'])}hz"
    dynamic = "-dynamic" if env.get("fidelity") == "dynamic" else ""  # Table 4.4 trains on the actual robot too
    return f"{env['scene']}-{what}-{env['shield']}{dynamic}-s{env['seed']}"


def publish(run_dir: Path, root: Path = POLICIES_DIR, name: str | None = None, command: str | None = None) -> Path:
    """Copy a finished training run's policy, config and learning curve (gzipped) to results/policies/<name>/
    (small files only: no checkpoints, no TensorBoard logs); `name` defaults to `policy_name` (Table 5.1's agents
    name their initial adjustment rate: benchmark.risk.study.agent_name); `command`, how the run was trained, goes
    into the summary so that the agent is reproducible. Returns the policy's new path."""
    from benchmark.training import policy_file as pf
    from benchmark.training.trainer import publish_curve

    run_dir = Path(run_dir)
    _, meta = pf.load(run_dir / "policy.pt")
    env = meta["env"]
    name = name or policy_name(env)
    dest = root / name
    dest.mkdir(parents=True, exist_ok=True)
    for f in ("policy.pt", "config.json"):
        shutil.copy2(run_dir / f, dest / f)
    publish_curve(run_dir, dest)
    summary = {k: meta[k] for k in ("iterations", "env_steps", "wall_clock_s")} | {
        "device": meta["provenance"]["device"], "machine": meta["provenance"]["machine"],
        "seed": meta["provenance"]["seed"], "commit": meta["provenance"]["commit"]} | (
        # a run that started from another's policy: env steps and wall-clock above include that policy's
        {"init_from": meta["provenance"]["init_from"]} if meta["provenance"].get("init_from") else {}) | (
        {"command": command} if command else {})
    (dest / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return dest / "policy.pt"


def evaluate(table: str, out: Path = THESIS_DIR, device: str = "cpu", worlds: int = 300, progress=None,
             root: Path = POLICIES_DIR, episodes: int = EVAL_EPISODES) -> list[dict]:
    """Evaluate every row of `table` that has a policy (900 episodes, stored under `out`); one dict per row."""
    from benchmark import runner

    if table == "3.1":
        return [_evaluate_velocity(row, out, device, root, episodes) for row in TABLES[table]]
    if table != "4.3":
        return [_evaluate_ablation(row, out, device, worlds, progress, root, episodes) for row in TABLES[table]]
    results = []
    for row in TABLES[table]:
        path = policy_file(row, root)
        entry = {"row": row, "ours": None, "policy": path}
        entry["seeds"] = []  # (seed, result row, env steps) of every committed seed, `row.seed` first
        more = [(seed, row.seed_name(seed)) for seed in row.more_seeds]
        if any((root / name / "policy.pt").is_file() for _, name in more) and row.seed_at_their_budget:
            first = (row.seed, row.seed_at_their_budget)  # the spread: agents of equal budget
        else:
            first = (row.seed, row.name)

        def evaluated(policy: Path) -> dict:  # stored: each agent evaluated once, however often it is asked for
            cfg = runner.RunConfig.make(scene=row.scene, shield=row.shield, policy=f"ppo:{policy}",
                                        targets=row.targets, episodes=episodes, worlds=worlds, device=device)
            return _evaluated_row(cfg, out, progress)

        for seed, name in (first, *more):
            seed_path = root / name / "policy.pt"
            if not seed_path.is_file():
                continue
            summary = seed_path.parent / "summary.json"
            steps = json.loads(summary.read_text()).get("env_steps") if summary.is_file() else None
            entry["seeds"].append((seed, evaluated(seed_path), steps))
        if path.is_file():
            entry["ours"] = evaluated(path)
            summary = path.parent / "summary.json"
            entry["budget"] = json.loads(summary.read_text()) if summary.is_file() else None
        results.append(entry)
    return results


def _evaluate_ablation(row: Ablation, out: Path, device: str, worlds: int, progress, root: Path,
                       episodes: int) -> dict:
    from benchmark import registry, runner

    entry = {"row": row, "ours": None, "policy": None}
    if row.agent is None:
        return entry
    policy = row.agent
    if row.agent != "random":
        path = root / row.agent / "policy.pt"
        if not path.is_file():
            return entry
        policy, entry["policy"] = f"ppo:{path}", path
    shield_config = registry.shield_config(row.shield, **dict(row.shield_options)) if row.shield_options else None
    cfg = runner.RunConfig.make(scene=row.scene, shield=row.shield, policy=policy, targets=row.targets,
                                episodes=episodes, worlds=worlds, device=device, shield_config=shield_config,
                                **dict(row.env_options))
    entry["ours"] = _evaluated_row(cfg, out, progress)
    return entry


def _evaluated_row(cfg, out: Path, progress) -> dict:
    """The stored result row of `cfg` at EVAL_SEED, run first unless OUT/<scene>.csv already holds it."""
    from benchmark import runner

    runner.run(cfg, [EVAL_SEED], out, resume=True, progress=progress)
    mine = [r for r in runner.read_rows(out / f"{cfg.scene}.csv")
            if r["config_hash"] == cfg.hash() and r["seed"] == EVAL_SEED]
    return mine[-1]


def _evaluate_velocity(row: VelocityRow, out: Path, device: str, root: Path, episodes: int) -> dict:
    """Table 3.1: the row's committed agent on `velocity_max.run_policy` (1000 trajectories of 5 s unless
    `episodes` says fewer); results kept in OUT/table_3_1.json per row and policy file, so that a rerun only
    evaluates what changed."""
    from benchmark.agents.ppo import file_digest

    entry = {"row": row, "ours": None, "policy": None}
    path = root / row.name / "policy.pt"
    if not path.is_file():
        return entry
    trajectories = min(VELOCITY_TRAJECTORIES, episodes)
    store = out / "table_3_1.json"
    stored = json.loads(store.read_text()) if store.is_file() else {}
    key = f"{row.name}:{file_digest(path)}:{trajectories}"
    if key not in stored:
        result = velocity_max.run_policy(f"ppo:{path}", row.frequency, row.shield, trajectories=trajectories,
                                         seed=EVAL_SEED, device=device)
        stored[key] = dataclasses.asdict(result)
        out.mkdir(parents=True, exist_ok=True)
        store.write_text(json.dumps(stored, indent=1, sort_keys=True) + "\n")  # after every row: none is lost
    entry["ours"], entry["policy"] = stored[key], path
    summary = path.parent / "summary.json"
    entry["budget"] = json.loads(summary.read_text()) if summary.is_file() else None
    return entry


def _velocity_markdown(results: list[dict]) -> str:
    lines = ["# Thesis Table 3.1 beside shieldbench", "",
             "Velocity maximisation, one iiwa (section 3.5.1, eq. 3.15), agents trained with PPO: the proposed "
             "mapping (kinematic shield) vs the static mapping onto [a_min, a_max] with soft or hard penalties "
             "(`penalty_soft`, `penalty_hard`). Thesis: 1000 trajectories of 5 s. Ours: the committed policy of each "
             "row (`results/policies/<row>/`), 1000 trajectories of 5 s from the environment's start (at rest, a "
             "random collision-free pose); velocities and positions normalised, extremes in continuous time "
             "(float64); a violation is any position or velocity limit exceeded by more than 1e-6. Regenerate with "
             "`shieldbench thesis --table 3.1`.", "",
             "| configuration | mean velocity: thesis / ours | max velocity: thesis / ours | max position: thesis / "
             "ours | violation rate: thesis / ours | training budget (ours) |",
             "| --- | --- | --- | --- | --- | --- |"]
    for e in results:
        row, ours = e["row"], e["ours"]
        if ours is None:
            lines.append(f"| {row.label} | {row.thesis_mean_velocity:.2f} / not trained yet | "
                         f"{row.thesis_max_velocity:.2f} / - | {row.thesis_max_position:.2f} / - | "
                         f"{row.thesis_violation_pct:.1f} % / - | - |")
            continue
        b = e.get("budget") or {}
        budget = f"{b['env_steps']:.2e} env steps, {b['wall_clock_s'] / 60:.0f} min on {b['device']}" if b else "-"
        lines.append(f"| {row.label} | {row.thesis_mean_velocity:.2f} / {ours['mean_velocity']:.2f} | "
                     f"{row.thesis_max_velocity:.2f} / {ours['max_velocity']:.2f} | "
                     f"{row.thesis_max_position:.2f} / {ours['max_position']:.2f} | "
                     f"{row.thesis_violation_pct:.1f} % / {100 * ours['violation_rate']:.1f} % | {budget} |")
    return "\n".join(lines) + "\n"


def _shaping_note(policy: Path) -> str:
    """", shaped (5 / 0.4 / 0.5)" where the policy's run trained with the reach shaping (EnvConfig.reach_bonus,
    action_penalty, braking_penalty), else ""."""
    config = Path(policy).parent / "config.json"
    env = json.loads(config.read_text())["config"].get("env", {}) if config.is_file() else {}
    from benchmark.envs.config import REACH_SHAPING

    weights = [env.get(name, 0.0) for name in REACH_SHAPING]
    return f", shaped ({' / '.join(f'{w:g}' for w in weights)})" if any(weights) else ""


_TRACKING_NOTE = (
    "The braking shield checks the setpoints with a 1 cm safety distance. On actual values that holds for the robot "
    "only while it follows its setpoints within 1 cm: the column \"largest tracking deviation\" gives the largest "
    "displacement of any capsule of the actual robot from its setpoints over the row's episodes, and the share of "
    "decision steps in which a drive saturated. A saturated drive lags by many centimetres, and then a collision of "
    "the actual robot is possible behind the shield (`results/diagnostics/dynamic_tracking_margin.txt`: a candidate "
    "agent collided in 1 of 300 episodes). Behind the torque check at tau_max (the rows \"ours: ... the torque "
    "check (tau_max)\", not in the thesis) no candidate whose setpoints need more than the drives' torque limits is "
    "executed, so the drives follow the setpoints and the 1 cm covers the actual robot as well.")


def _tracking_text(ours: dict) -> str:
    """Table 4.4's tracking column: '12.3 cm, 4.5 % saturated' on actual values, '-' on the setpoints."""
    deviation, saturation = ours.get("tracking_deviation"), ours.get("torque_saturation")
    if ours.get("fidelity") != "dynamic" or deviation is None or math.isnan(float(deviation)):
        return "-"
    text = f"{100 * float(deviation):.3g} cm"  # three digits: 18.8 cm as well as 0.00291 cm
    if saturation is not None and not math.isnan(float(saturation)):
        text += f", {100 * float(saturation):.1f} % saturated"
    return text


def _ablation_markdown(table: str, results: list[dict]) -> str:
    third, column = THIRD_COLUMN[table]
    tracking = table == "4.4"  # its rows on actual values: how far the actual robot strayed from its setpoints
    what = {"4.4": "ARMAR-6 with simultaneous targets, with and without the braking shield in training and "
                   "evaluation",
            "4.5": "torque limits reduced by 40 %; the agents of Table 4.3 (trained with the collision check only) "
                   "evaluated without and with the torque check (`torque_check=true, torque_scale=0.6`); ours judge "
                   "the torques the setpoints need (inverse dynamics at the judge's 24 poses per step) against "
                   "0.6 tau_max; the row \"ours: ...\" is not in the thesis: an agent trained behind the torque "
                   "check"}[table]
    lines = [f"# Thesis Table {table} beside shieldbench", "",
             f"Thesis: Table {table} ({what}; 900 episodes of 8 s). Ours: 900 episodes of 8 s, judged at 24 poses per "
             "step, kinematic fidelity (the setpoints) except the rows on actual values (dynamic fidelity: the robot "
             "simulated with its drives and judged as it moves); regenerate with "
             f"`shieldbench thesis --table {table}`. An agent marked \"shaped (bonus / action / braking)\" trained on "
             "eq. 4.10 plus the reach shaping of the thesis' own agents (`results/diagnostics/reach_shaping.md`).",
             "",
             *([_TRACKING_NOTE, ""] if tracking else []),
             f"| configuration | target points/s: thesis / ours | episodes with collision: thesis / ours | {third}: "
             "thesis / ours | " + ("largest tracking deviation (ours) | " if tracking else "") + "agent (ours) |",
             "| --- | --- | --- | --- | --- |" + (" --- |" if tracking else "")]
    pct = lambda x: "-" if x is None else f"{x:.1f} %"  # noqa: E731
    rate = lambda x: "-" if x is None else f"{x:.2f}"  # noqa: E731
    for e in results:
        row, ours = e["row"], e["ours"]
        if ours is None:
            missing = f"{row.needs} (`results/policies/{row.agent}/`)" if row.needs else \
                f"no policy in results/policies/{row.agent}/"
            lines.append(f"| {row.label} | {rate(row.thesis_targets)} / - | {pct(row.thesis_collisions_pct)} / - | "
                         f"{pct(row.thesis_third_pct)} / - | " + ("- | " if tracking else "") +
                         f"not trained yet: {missing} |")
            continue
        mine = ours[column]
        mine = "-" if mine is None or (isinstance(mine, float) and math.isnan(mine)) else f"{100 * mine:.1f} %"
        if row.shield == "kinematic" and column == "adjustment_rate":
            mine = "-"  # nothing to adjust without a collision check
        agent = row.agent if row.agent == "random" else f"`{row.agent}`{_shaping_note(e['policy'])}"
        lines.append(f"| {row.label} | {rate(row.thesis_targets)} / {ours['targets_per_second']:.2f} | "
                     f"{pct(row.thesis_collisions_pct)} / {100 * ours['collision_any']:.1f} % | "
                     f"{pct(row.thesis_third_pct)} / {mine} | " +
                     (f"{_tracking_text(ours)} | " if tracking else "") + f"{agent} |")
    return "\n".join(lines) + "\n"


def _over_seeds(entry: dict) -> str:
    """Target points/s over the row's committed seeds (mean and sample standard deviation) and their training
    budget, when it has several."""
    seeds = entry.get("seeds") or []
    if len(seeds) < 2:
        return ""
    values = np.array([float(r["targets_per_second"]) for _, r, _ in seeds])
    each = ", ".join(f"s{seed} {float(r['targets_per_second']):.2f}" for seed, r, _ in seeds)
    steps = [s for _, _, s in seeds]
    if None in steps:
        budget = ""
    elif len(set(steps)) == 1:
        budget = f" at {steps[0]:.2e} env steps each"
    else:
        budget = " at " + " / ".join(f"{s:.2e}" for s in steps) + " env steps"
    return f" (over {len(seeds)} seeds{budget} {values.mean():.2f} ± {values.std(ddof=1):.2f}: {each})"


def markdown(table: str, results: list[dict]) -> str:
    if table == "3.1":
        return _velocity_markdown(results)
    if table != "4.3":
        return _ablation_markdown(table, results)
    lines = [f"# Thesis Table {table} beside shieldbench",
             "",
             "Thesis: Table 4.3 (agents trained with PPO behind the braking shield, 900 episodes of 8 s, 1 cm safety "
             "distance). Ours: the committed policy of each row (`results/policies/<row>/`), evaluated on "
             f"{EVAL_EPISODES} episodes of 8 s with the braking shield (certified check), judged at 24 poses per "
             "step; regenerate with `shieldbench thesis --table 4.3`. Training budget: env steps and the run's own "
             "wall-clock (`results/policies/<row>/summary.json` says how and where each was trained); \"shaped\": "
             "trained on eq. 4.10 plus the reach shaping of the thesis' own agents (a bonus per target, penalties for "
             "actions near +-1 and for braking rollouts within 5 cm of a collision; "
             "`results/diagnostics/reach_shaping.md`), evaluated like every row on target points/s.",
             "",
             "| configuration | target points/s, all arms: thesis / ours | per arm: thesis / ours | closest distance "
             "(cm): thesis / ours (closest of any episode; mean of the episodes' closest) | adjustment rate: thesis / "
             "ours | collisions (ours) | training budget (ours) |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for e in results:
        row, ours = e["row"], e["ours"]
        thesis_arms = ", ".join(f"{x:.2f}" for x in row.per_arm)
        if ours is None:
            lines.append(f"| {row.label} | {row.total:.2f} / not trained yet | {thesis_arms} / - | "
                         f"{row.closest_cm:.2f} / - | {row.adjustment_pct:.1f} % / - | - | - |")
            continue
        arms = ", ".join(f"{float(x):.2f}" for x in str(ours["targets_per_second_per_arm"]).split(";"))
        b = e.get("budget") or {}
        budget = (f"{b['env_steps']:.2e} env steps, {b['wall_clock_s'] / 60:.0f} min on {b['device']}"
                  if b else "-") + _shaping_note(e["policy"])
        closest = f"{ours['closest_distance_min'] * 100:.2f} (mean {ours['closest_distance'] * 100:.2f})"
        lines.append(f"| {row.label} | {row.total:.2f} / {ours['targets_per_second']:.2f}{_over_seeds(e)} | "
                     f"{thesis_arms} / {arms} | "
                     f"{row.closest_cm:.2f} / {closest} | {row.adjustment_pct:.1f} % / "
                     f"{ours['adjustment_rate'] * 100:.1f} % | {ours['collision_any'] * 100:.1f} % | {budget} |")
    return "\n".join(lines) + "\n"
