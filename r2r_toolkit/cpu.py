"""What this CPU is and which features decide the toolkit's speed (a leaf module).

Every speed figure names the CPU features it was measured with; :func:`cpu_description` is what
the benchmarks and the zoo cards record.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

#: the SIMD / matrix features that decide the fast SAC's (and the benchmarks') speed
CPU_FEATURES = ("avx2", "avx512f", "avx512_bf16", "amx_bf16", "amx_tile")


def cpu_info() -> tuple[str, set[str]]:
    """The CPU's model name and feature flags from /proc/cpuinfo (``("", set())`` where there is none)."""
    model, flags = "", set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and ":" in line and not model:
                model = line.split(":", 1)[1].strip()
            elif line.startswith("flags") and ":" in line and not flags:
                flags = set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return model, flags


def cpu_description() -> dict[str, Any]:
    """Model name, core count and the features of :data:`CPU_FEATURES` this CPU has."""
    model, flags = cpu_info()
    return {"model": model or platform.processor() or platform.machine(),
            "features": [f for f in CPU_FEATURES if f in flags], "cores": os.cpu_count()}


def cpu_label() -> str:
    """One line for a speed figure: model, cores and features."""
    d = cpu_description()
    return f"{d['model']}, {d['cores']} cores, features {', '.join(d['features']) or 'none of ' + ', '.join(CPU_FEATURES)}"
