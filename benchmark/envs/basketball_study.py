"""Table 5.2's figures for an agent on the basketball task (thesis section 5.5): baskets scored per second and the
time until a collision, behind a shield, in the space, ball and human scenes.

Every world runs `seconds` of simulated time; an episode that ends on a collision starts afresh (a new start, a new
hoop) and the clock goes on, as does one that times out. Baskets per second: all baskets over all observed time;
time until a collision: all observed time over the number of collisions (an exponential waiting time's estimate
with censoring, as benchmark/backup_study.py does for Tables 4.7 and 4.8), "> T" where none occurred. The
starts are random collision-free poses (not filtered by the backup policy's safety as in Table 4.8).

    python -m benchmark.envs.basketball_study --scene space --policy random --shield learned_backup \
        --worlds 64 --seconds 60
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

THESIS_5_2 = {  # random agent: baskets/s, time until collision; trained agent: the same (Table 5.2, with A)
    "space": (0.007, "831.5 s", 1.84, "> 20 000 s"),
    "ball": (0.010, "78.4 s", 1.38, "86.2 s"),
    "human": (0.008, "1258.1 s", 1.19, "> 20 000 s"),
}


@dataclasses.dataclass
class Figures:
    scene: str
    policy: str
    shield: str
    worlds: int
    seconds: float  # observed in total (all worlds)
    baskets: int
    collisions: int
    adjustment_rate: float  # share of decisions the shield replaced
    wall_s: float
    # the files measured with (the results store's input_files column); JSON rows written before 2026-12-22
    # lack it, and the table marks them (_unrecorded)
    input_files: str

    @property
    def baskets_per_second(self) -> float:
        return self.baskets / self.seconds

    @property
    def time_until_collision(self) -> float:
        return self.seconds / self.collisions if self.collisions else float("inf")

    def text(self) -> str:
        t = f"{self.time_until_collision:.1f} s" if self.collisions else f"> {self.seconds:.0f} s"
        return (f"{self.scene}: {self.policy} behind {self.shield}: {self.baskets_per_second:.4f} baskets/s "
                f"({self.baskets} in {self.seconds:.0f} s), time until collision {t} ({self.collisions} collisions), "
                f"adjustment rate {self.adjustment_rate:.1%}")


def measure(scene: str, policy: str = "random", shield: str = "learned_backup", worlds: int = 64,
            seconds: float = 60.0, seed: int = 0, device: str = "cpu", shield_options: dict | None = None,
            episode_seconds: float = 8.0, progress=None) -> Figures:
    """Baskets per second and time until collision of `policy` ("random" or "ppo:PATH") behind `shield`."""
    from benchmark.agents import make_policy
    from benchmark.envs import make_env

    env = make_env(scene, task="basketball", shield=shield, num_worlds=worlds, seed=seed, device=device,
                   episode_seconds=episode_seconds, shield_options=shield_options or None)
    env.keep_finished = False
    agent = make_policy(policy, env, seed=seed + 1)
    steps = int(round(seconds / env.dt))
    baskets = collisions = 0
    adjusted = 0.0
    started = time.perf_counter()
    obs = env.observe()
    for i in range(steps):
        obs, _, _, _, info = env.step(agent(obs))
        adjusted += float(info["adjusted"].numpy().mean())
        ended = info["episodes"]
        if len(ended):
            baskets += int(np.round(ended.baskets_per_second * ended.seconds).sum())
            collisions += int(ended.any_collision.sum())
        if progress is not None:
            progress(i + 1, steps)
    baskets += int(env.task_state.baskets.numpy().sum())  # the episodes still running (censored)
    return Figures(scene=scene, policy=policy, shield=shield, worlds=worlds, seconds=steps * env.dt * worlds,
                   baskets=baskets, collisions=collisions, adjustment_rate=adjusted / steps,
                   wall_s=time.perf_counter() - started, input_files=input_files(env.config, policy))


def input_files(config, policy: str) -> str:
    """The files the figures were measured with, as the results store's input_files column writes them
    (`benchmark.runner.input_files_text`: the trained task policy, the learned backup, the risk network and the
    trained human, each role=path@sha1), so that Table 5.2 leaves out a row whose agent has been trained anew."""
    from benchmark import runner
    from benchmark.agents.ppo import policy_path

    path = policy_path(policy)
    return runner.input_files_text(({} if path is None else {"policy": path}) | config.input_files())


def _when(row: dict) -> str:
    return f"{row['time_until_collision']:.1f} s" if row["collisions"] else f"> {row['seconds']:.0f} s"


def markdown_table_5_2(rows: list[dict]) -> str:
    """Table 5.2 beside the thesis from `--json` rows: per scene and shield (with its options) the random agent's
    figures and, where measured, the trained agent's (a row whose policy is "ppo:PATH"; the latest of each)."""
    def key(r):
        return r["scene"], r["shield"], json.dumps(r.get("options", {}), sort_keys=True)

    from benchmark import runner

    random, trained = {}, {}
    for r in rows:
        (random if r["policy"] == "random" else trained)[key(r)] = r
    # the latest row of a cell measured with files that hold other bytes now (an agent trained anew) describes
    # none of today's files: its cell stays empty until it is measured again (older rows are older still)
    stale = []
    for cells in (random, trained):
        for k, r in list(cells.items()):
            if runner.changed_input_files(r.get("input_files", runner.UNRECORDED)):
                stale.append(r)
                del cells[k]
    lines = ["# Thesis Table 5.2 beside shieldbench", "",
             "The basketball task (`task=\"basketball\"`, `benchmark/envs/basketball.py`) in the space, ball and human "
             "scenes behind the learned-backup shield (N = 20) and behind the risk shield (variant A, q_Th of Table "
             "5.1's first operating point per scene, `results/thesis/risk_thresholds.json`); 64 worlds, seed 0, the "
             "simulated time of all worlds together in the last column (the CPU's wall-clock beside it). Baskets per "
             "second and the time until a collision (observed time over collisions). Thesis / ours; the thesis' "
             "agents were trained with A. Rows: `table_5_2.jsonl` "
             "(`python -m benchmark.envs.basketball_study --scene S --policy P --shield SHIELD [--shield-option "
             "...] --worlds 64 --seconds 120 --json results/thesis/table_5_2.jsonl`); this file: `python -m "
             "benchmark.envs.basketball_study --render results/thesis/table_5_2.md --json "
             "results/thesis/table_5_2.jsonl`.", "",
             "| scene | shield | random agent: baskets/s | random agent: time until collision | adjustment rate | "
             "trained agent: baskets/s | trained agent: time until collision | trained: adjustment rate | agent | "
             "simulated in wall-clock (random; trained) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for k in sorted(set(random) | set(trained), key=lambda k: (k[1], list(THESIS_5_2).index(k[0])
                                                                  if k[0] in THESIS_5_2 else 99, k[2])):
        scene, shield, options = k
        thesis = THESIS_5_2.get(scene, ("-", "-", "-", "-"))
        r, t = random.get(k), trained.get(k)
        opts = json.loads(options)
        label = shield + (f" ({', '.join(f'{a}={b}' for a, b in opts.items())})" if opts else "")
        lines.append(
            f"| {scene} | {label} | {thesis[0]} / " + (f"{r['baskets_per_second']:.3f}{_unrecorded(r)}" if r else "-") +
            f" | {thesis[1]} / " + (f"{_when(r)} ({r['collisions']} collisions)" if r else "-") +
            " | " + (f"{100 * r['adjustment_rate']:.1f} %" if r else "-") +
            f" | {thesis[2]} / " + (f"{t['baskets_per_second']:.3f}" if t else "not trained yet") +
            f" | {thesis[3]} / " + (f"{_when(t)} ({t['collisions']} collisions)" if t else "-") +
            " | " + (f"{100 * t['adjustment_rate']:.1f} %" if t else "-") +
            " | " + (t["policy"].removeprefix("ppo:") + _unrecorded(t) if t else "-") + " | " +
            "; ".join(f"{x['seconds']:.0f} s in {x['wall_s']:.0f} s" for x in (r, t) if x) + " |")
    if stale:
        lines += ["", f"Left out {len(stale)} rows measured with files that have changed since ("
                  + ", ".join(sorted({f"{r['scene']} {r['shield']} {r['policy'].removeprefix('ppo:')}" for r in stale}))
                  + "; their input_files): measure them again."]
    if any(_unrecorded(r) for r in (*random.values(), *trained.values())):
        lines += ["", "(files unrecorded): a row measured before the rows named the files they were measured with; "
                  "it may describe an earlier version of its agent."]
    return "\n".join(lines) + "\n"


def _unrecorded(row: dict) -> str:
    from benchmark import runner

    return " (files unrecorded)" if row.get("input_files", runner.UNRECORDED) == runner.UNRECORDED else ""


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m benchmark.envs.basketball_study")
    p.add_argument("--scene", action="append", help="space, ball, human (repeatable; default all three)")
    p.add_argument("--policy", default="random")
    p.add_argument("--shield", default="learned_backup")
    p.add_argument("--shield-option", action="append", default=[], help="NAME=VALUE, e.g. forecast=stochastic")
    p.add_argument("--worlds", type=int, default=64)
    p.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per world")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--json", default=None, help="append the figures to this JSON-lines file")
    p.add_argument("--render", default=None, help="only write Table 5.2 (markdown) from --json's rows to this file")
    args = p.parse_args(argv)
    if args.render:
        if not args.json or not os.path.isfile(args.json):
            p.error(f"--render needs --json, an existing file of rows to render (got {args.json!r})")
        rows = [json.loads(line) for line in open(args.json) if line.strip()]
        with open(args.render, "w") as out:
            out.write(markdown_table_5_2(rows))
        return 0
    import warp as wp

    wp.config.quiet = True
    from benchmark import machine
    from benchmark.options import parse_options

    options = parse_options(args.shield_option, "--shield-option")  # numbers and booleans as shieldbench reads them
    print(f"machine: {machine.describe(args.device)}", flush=True)
    for scene in args.scene or list(THESIS_5_2):
        f = measure(scene, args.policy, args.shield, args.worlds, args.seconds, args.seed, args.device, options)
        thesis = THESIS_5_2.get(scene)
        print(f.text() + f"; {f.wall_s:.0f} s wall" + (f"; thesis random {thesis[0]} baskets/s, {thesis[1]}, "
                                                        f"trained {thesis[2]} baskets/s, {thesis[3]}"
                                                        if thesis else ""), flush=True)
        if args.json:
            with open(args.json, "a") as out:
                out.write(json.dumps(dataclasses.asdict(f) | {"options": options, "seed": args.seed,
                                                              "baskets_per_second": f.baskets_per_second,
                                                              "time_until_collision": f.time_until_collision,
                                                              "machine": machine.describe(args.device)}) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
