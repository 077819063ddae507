"""The kinematic shield on a CUDA device: the same answers as on the CPU, the guarantee, then throughput.

Usage (on a machine with a GPU): python -m benchmark.perf.gpu_kinematic [--out DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import warp as wp

from benchmark import machine
from benchmark.perf import kinematic
from shields.kinematic import KinematicShield
from benchmark.perf.kinematic_cases import feasible_states, normalised_excess, random_limits, random_states


def same_answers(device: str, dt: float = 0.1) -> float:
    """Largest difference (x acceleration range) between CUDA and CPU float64 bounds on random states."""
    rng = np.random.default_rng(7)
    limits = random_limits(rng, 40, dt)
    p, v, a = random_states(rng, limits, 4096)
    cpu = KinematicShield(limits, dt, device="cpu", dtype=np.float64).bounds(p, v, a)
    gpu = KinematicShield(limits, dt, device=device, dtype=np.float64)
    lo, hi = (x.numpy() for x in gpu.bounds(*(wp.array(x, dtype=wp.float64, device=device) for x in (p, v, a))))
    span = gpu.limits.acceleration_max - gpu.limits.acceleration_min
    return float(max(np.max(np.abs(lo - cpu[0]) / span), np.max(np.abs(hi - cpu[1]) / span)))


def guarantee(device: str, dt: float = 0.1, worlds: int = 512, steps: int = 300) -> float:
    """Worst normalised limit excess (continuous time) of random actions through the float32 shield on CUDA."""
    rng = np.random.default_rng(8)
    limits = random_limits(rng, 40, dt)
    shield = KinematicShield(limits, dt, device=device, dtype=np.float32)
    p, v, a = (wp.array(x.astype(np.float32), device=device) for x in feasible_states(rng, limits, worlds, dt))
    worst = -np.inf
    for k in range(steps):
        action = rng.uniform(-1, 1, (worlds, 40)) if k % 40 < 20 else np.sign(rng.uniform(-1, 1, (worlds, 40)))
        a1 = shield.next_acceleration(wp.array(action.astype(np.float32), device=device), p, v, a)
        excess = normalised_excess(*(x.numpy().astype(np.float64) for x in (p, v, a, a1)), shield.limits, dt)
        worst = max(worst, max(float(np.max(e)) for e in excess.values()))
        p, v, a = shield.step(p, v, a, a1)
    return worst


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default="cuda")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    wp.config.quiet = True
    where = machine.describe(args.device)
    print(where)
    report = {"machine": where}
    report["cuda_vs_cpu_float64_max_diff"] = same_answers(args.device)
    print(f"CUDA vs CPU float64 bounds, max difference / acceleration range: "
          f"{report['cuda_vs_cpu_float64_max_diff']:.2e}")
    report["float32_worst_excess"] = guarantee(args.device)
    print(f"float32 on CUDA, 512 worlds x 40 random joints x 300 steps: worst normalised excess "
          f"{report['float32_worst_excess']:.2e}")
    for dtype in (np.float32, np.float64):
        rows, _ = kinematic.run((1, 64, 4096, 65536, 262144, 1048576, 4194304), args.device, 0.1, dtype,
                                min_seconds=0.5, peer=False)
        report[np.dtype(dtype).name] = [r.__dict__ for r in rows]
        for r in rows:
            print(f"{np.dtype(dtype).name} W={r.worlds:>8} joints={r.worlds * 7:>9} "
                  f"{r.joint_bounds_per_s:.3e} joint-bounds/s ({r.seconds_per_call * 1e6:.1f} us per call)")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "gpu_kinematic.json").write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
