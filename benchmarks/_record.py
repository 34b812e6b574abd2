"""What every benchmark script writes beside its figures: summary statistics, the machine, the file.

Imported by the scripts of this folder (``from _record import ...``; each script puts its own
folder on ``sys.path`` when run as ``python benchmarks/bench_X.py``).
"""

from __future__ import annotations

import datetime
import json
import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Iterable


def stats(xs: Iterable[float]) -> dict:
    """Median, 95th percentile and most of ``xs``."""
    import numpy as np

    a = np.asarray(list(xs), dtype=np.float64)
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def machine(packages: Iterable[str] = ("numpy", "numba")) -> dict:
    """The date (UTC), CPU, core count, load average and the versions of Python and ``packages``."""
    versions = {"python": platform.python_version()}
    for pkg in packages:
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    return {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": platform.machine(), "processor": platform.processor() or None,
            "cpu_count": os.cpu_count(), "load_average": list(os.getloadavg()), "platform": platform.platform(),
            "versions": versions}


def write(record: dict, out: str | Path) -> Path:
    """Write ``record`` as indented JSON to ``out`` atomically (a run cut short leaves the old file)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(out.suffix + ".tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    tmp.replace(out)
    return out
