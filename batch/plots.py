"""PNG pictures (matplotlib is optional: without it the pictures are skipped with a note)."""
from __future__ import annotations

import sys


def _pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        return plt
    except ImportError:
        print("camnet: matplotlib is not installed; skipping the PNG plots", file=sys.stderr)
        return None


def convergence(path, history: dict, method: str) -> bool:
    """Best / mean / worst of each generation's feasible networks and the best so far (paper's Figure 6)."""
    plt = _pyplot()
    if plt is None:
        return False
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=110)
    x = history["nfev"]
    for key, style in (("worst", ":"), ("mean", "--"), ("best", "-"), ("best_so_far", "-")):
        pts = [(a, b) for a, b in zip(x, history[key]) if b is not None]
        if pts:
            xs, ys = zip(*pts)
            ax.plot(xs, ys, style, lw=2 if key == "best_so_far" else 1,
                    label={"best_so_far": "best so far"}.get(key, f"{key} of generation"))
    ax.set_yscale("log")
    ax.set_xlabel("networks evaluated")
    ax.set_ylabel("criterion (scene units²)")
    ax.set_title(f"camnet {method}: convergence")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True
