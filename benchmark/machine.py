"""What a benchmark ran on, printed beside every figure."""

from __future__ import annotations

import os
import platform


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe(device: str = "cpu") -> str:
    """One line: the device a benchmark ran on and the host around it."""
    import warp as wp

    dev = wp.get_device(device)
    host = f"{cpu_name()}, {os.cpu_count()} logical cores"
    if dev.is_cuda:
        return f"{dev.name} ({dev.alias}) on {host}"
    return f"CPU device (one Warp thread) on {host}"
