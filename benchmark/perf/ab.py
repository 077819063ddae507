"""Same-run A/B of a `shieldbench perf` command at two git commits (a change must not cost speed).

    python -m benchmark.perf.ab --a c850bfa --b HEAD --reps 5 -- perf env --scene one_iiwa --shield braking

Each commit is checked out into its own git worktree (under --workdir); the command runs alternately at A and B,
`--reps` times each, in fresh processes, and the best figure of each table row (the run least disturbed by
anything else on the machine: the largest, for throughput columns) is compared. Prints one line per row: the
figures at A and B and B / A. Columns that hold times (lower is better) are compared the same way: read only the
throughput columns.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUNNER = """
import sys
sys.meta_path = [f for f in sys.meta_path if "editable" not in repr(f).lower()]  # the worktree, not the install
sys.path.insert(0, sys.argv[1])
sys.argv = ["shieldbench"] + sys.argv[2:]
from benchmark.cli import app
app()
"""
NUMBER = re.compile(r"[0-9.]+e[+-][0-9]+|[0-9]+\\.[0-9]+|[0-9]+")


def worktree(commit: str, workdir: Path) -> Path:
    """A worktree at `commit`, named by its resolved hash: a name like HEAD or HEAD~1 means another commit after
    every new commit, so a worktree is never reused by name alone."""
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--verify", f"{commit}^{{commit}}"], check=True,
                         capture_output=True, text=True).stdout.strip()
    path = workdir / sha[:12]
    if path.exists():
        here = subprocess.run(["git", "-C", str(path), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        if here.strip() == sha:
            return path
        subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(path)], capture_output=True)
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-f", "--detach", str(path), sha], check=True,
                   capture_output=True)
    return path


def table_rows(output: str) -> dict[str, list[float]]:
    """Rows of a Rich table ("│ 64 │ 1.2e+04 │ ...") as first cell -> the numbers of the other cells."""
    rows = {}
    for line in output.splitlines():
        if line.startswith("│"):
            cells = [c.strip() for c in line.strip("│").split("│")]
            rows[cells[0]] = [float(m.group()) for c in cells[1:] for m in [NUMBER.search(c)] if m]
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--a", required=True, help="the commit before")
    parser.add_argument("--b", default="HEAD", help="the commit after")
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "shieldbench-ab")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="after --: the shieldbench arguments")
    args = parser.parse_args(argv)
    command = [c for c in args.command if c != "--"]
    trees = {name: worktree(commit, args.workdir) for name, commit in (("A", args.a), ("B", args.b))}
    script = args.workdir / "run_at.py"
    script.write_text(RUNNER)
    best: dict[str, dict[str, list[float]]] = {"A": {}, "B": {}}
    for _ in range(args.reps):
        for name, tree in trees.items():
            proc = subprocess.run([sys.executable, str(script), str(tree), *command], capture_output=True, text=True,
                                  cwd=tree)
            if proc.returncode != 0:  # a failed run measures nothing: say why instead of printing an empty A/B
                sys.exit(f"the command failed at {name} ({tree}), exit {proc.returncode}:\n"
                         f"{(proc.stdout + proc.stderr)[-2000:]}")
            out = proc.stdout
            for key, values in table_rows(out).items():
                old = best[name].get(key)
                best[name][key] = values if old is None else [max(x, y) for x, y in zip(old, values)]
    print(f"A = {args.a}, B = {args.b}, best of {args.reps} runs each: shieldbench {' '.join(command)}")
    for key in best["A"]:
        a, b = best["A"][key], best["B"].get(key, [])
        ratios = " ".join(f"{y / x:.3f}" for x, y in zip(a, b) if x)
        print(f"{key:>8}: A {' '.join(f'{x:.3g}' for x in a)} | B {' '.join(f'{y:.3g}' for y in b)} | B/A {ratios}")


if __name__ == "__main__":
    main()
