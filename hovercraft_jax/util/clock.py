"""How long this process has run: what a fresh ``hovercraft-mc`` process spends before its work."""

from __future__ import annotations

import os

__all__ = ["process_age"]


def process_age() -> float:
    """Seconds since this process started [s] (Linux, from /proc; 0 where it cannot tell)."""
    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            start_ticks = float(fh.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
        return max(uptime - start_ticks / os.sysconf("SC_CLK_TCK"), 0.0)
    except (OSError, ValueError, IndexError, AttributeError):
        return 0.0
