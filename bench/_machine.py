"""The machine a benchmark ran on (CPU model, cores, load average, versions), for its report."""

from __future__ import annotations

import os
import platform


def machine_info() -> dict[str, object]:
    import numpy
    import scipy

    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = (float("nan"),) * 3
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "load_average_1_5_15": [round(x, 2) for x in load],
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
    }


def write_report(out: dict, json_path=None, *, echo: bool = True) -> int:
    """Add :func:`machine_info` to ``out`` as ``machine``, print it as JSON (``echo``) and write it
    to ``json_path`` when given; returns exit code 0 for ``main``."""
    import json

    out["machine"] = machine_info()
    text = json.dumps(out, indent=1)
    if echo:
        print(text)
    if json_path:
        json_path.write_text(text + "\n")
    return 0
