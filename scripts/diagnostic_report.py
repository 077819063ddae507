"""The report of a diagnostic script (scripts/*.py writing to results/diagnostics/): its lines go to stdout and,
with --out, to a file, the command that made them first, so that a committed log says how to make it again
(Warp's own log stays out: it is made quiet)."""

from __future__ import annotations

import sys

import warp as wp


class Report:
    def __init__(self, script: str):
        wp.config.quiet = True
        self.lines: list[str] = []
        self(" ".join(["#", "python", f"scripts/{script}", *sys.argv[1:]]))

    def __call__(self, line: str) -> None:
        self.lines.append(line)
        sys.stdout.write(line + "\n")

    def save(self, path: str | None, append: bool = False) -> None:
        """Write the report to `path` (None: nowhere); `append` adds it, after a blank line, to what is there."""
        if path:
            with open(path, "a" if append else "w") as f:
                f.write("\n".join(self.lines) + ("\n\n" if append else "\n"))
