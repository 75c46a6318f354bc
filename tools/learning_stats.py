"""Pool the seeds of several ``benchmarks/fast_sac.py --mode learning`` logs and compare methods.

Usage: ``python tools/learning_stats.py LOG [LOG ...]`` (each LOG the printed output of one
learning run; its last line is the JSON summary). Prints, per method, the final evaluation
return and the final models' test-case scores over all pooled seeds (mean +- sample std, n), and
Welch's t-test p-value of each fast-SAC method against SB3.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import stats


def _summary(path: Path) -> dict:
    lines = [ln for ln in path.read_text().splitlines() if ln.startswith("{")]
    if not lines:
        raise SystemExit(f"{path}: no JSON summary line (did the learning run finish?)")
    return json.loads(lines[-1])


def pooled(paths: list[Path]) -> dict[str, dict[str, list[float]]]:
    """method -> metric -> one value per seed, over all logs."""
    out: dict[str, dict[str, list[float]]] = {}
    for p in paths:
        for method, d in _summary(p).items():
            m = out.setdefault(method, {})
            m.setdefault("final eval return", []).extend(c[-1] for c in d["curves"].values())
            for case, metrics in d.get("cases", {}).items():
                for k, values in metrics.items():
                    m.setdefault(f"{case} {k}", []).extend(values)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("logs", nargs="+", type=Path)
    data = pooled(ap.parse_args().logs)
    metrics = list(data["sb3"])
    methods = list(data)
    print("| metric | " + " | ".join(methods) + " | " + " | ".join(f"p {m} vs sb3" for m in methods[1:]) + " |")
    print("|---" * (2 * len(methods)) + "|")
    for k in metrics:
        cells, p = [], []
        for m in methods:
            v = np.asarray(data[m][k], float)
            v = v[np.isfinite(v)]
            cells.append(f"{v.mean():.4g} +- {v.std(ddof=1):.2g} (n={v.size})" if v.size > 1 else "—")
        a = np.asarray(data["sb3"][k], float)
        for m in methods[1:]:
            b = np.asarray(data[m][k], float)
            a_, b_ = a[np.isfinite(a)], b[np.isfinite(b)]
            p.append(f"{stats.ttest_ind(a_, b_, equal_var=False).pvalue:.3f}" if min(a_.size, b_.size) > 1 else "—")
        print(f"| {k} | " + " | ".join(cells) + " | " + " | ".join(p) + " |")


if __name__ == "__main__":
    main()
