"""Learning curves from runs' metrics.h5: success rate and episode return against environment steps.

    python -m grit_cli.rl.curve runs/teacher_ycb_all_grit_s0 --out curve.png

Dotted vertical lines mark where a run was resumed (config.json "invocations").
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from grit_cli.rl.metrics import read_metrics


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Mean over the last `window` finite values (nan where there are none yet)."""
    out = np.full(len(y), np.nan)
    for i in range(len(y)):
        w = y[max(0, i - window + 1) : i + 1]
        w = w[np.isfinite(w)]
        if len(w):
            out[i] = w.mean()
    return out


def plot_curve(runs: list[Path], out: Path, window: int = 10, title: str = "") -> Path:
    """Write a PNG of success rate and mean episode return against env steps for each run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    for run in runs:
        run = Path(run)
        m = read_metrics(run)
        x = m["env_steps"] / 1e6
        for ax, key, scale in ((ax_s, "train/success_rate", 100.0), (ax_r, "train/episode_return", 1.0)):
            y = m[key] * scale
            (line,) = ax.plot(x, smooth(y, window), label=run.name)
            ax.plot(x, y, color=line.get_color(), alpha=0.2, linewidth=0.8)
        cfg = run / "config.json"
        if cfg.exists():
            for inv in json.loads(cfg.read_text()).get("invocations", [])[1:]:
                i = inv["start_iteration"]
                if 0 < i <= len(x):
                    for ax in (ax_s, ax_r):
                        ax.axvline(x[i - 1], color=line.get_color(), linestyle=":", linewidth=0.8)
    ax_s.set(xlabel="environment steps (millions)", ylabel="success rate (%)", ylim=(0, 100))
    ax_r.set(xlabel="environment steps (millions)", ylabel="mean episode return")
    ax_s.set_title(f"success (lifted 5 cm, held 3 s); mean of {window} iterations", fontsize=9)
    ax_r.set_title("episode return", fontsize=9)
    for ax in (ax_s, ax_r):
        ax.grid(alpha=0.3)
    ax_s.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--out", type=Path, default=Path("curve.png"))
    p.add_argument("--window", type=int, default=10)
    p.add_argument("--title", default="")
    a = p.parse_args(argv)
    print(plot_curve(a.runs, a.out, a.window, a.title))


if __name__ == "__main__":
    main()
