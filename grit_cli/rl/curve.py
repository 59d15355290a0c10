"""Learning curves from runs' metrics.h5, overall and per finger group, and the benchmark row of a run.

    python -m grit_cli.rl.curve runs/teacher_ycb_all_grit_s0 --out curve.png
    python -m grit_cli.rl.curve runs/a runs/b --table        # BENCHMARKS.md rows (last 50 iterations)
    python -m grit_cli.rl.curve runs/a runs/b --at 0.5,1,1.5  # success at equal samples (M env steps)
    python -m grit_cli.rl.curve runs/cpu runs/gpu --at-iter 100,200,300 --x iterations  # at equal updates
    python -m grit_cli.rl.curve runs/gpu_a runs/gpu_b --at-min 10,20,30  # at equal training time (minutes)
    python -m grit_cli.rl.curve runs/a runs/b --x time --out t.png   # at equal training time

The figure: success rate and episode return against environment steps, then success, lift height,
alpha_mimic, r_o and squeeze (the engaged links' opposing force when the lift starts) per finger group
(2-3 and 4-5 digits engaged; dashed). Dotted vertical lines mark where a run was resumed (config.json
"invocations").
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from grit_cli.rl.metrics import MetricsTable, read_metrics, window_means

GROUPS = ("2-3", "4-5")
STEP_WINDOW = 0.1e6  # --at: success over the iterations of the 0.1 M steps up to each count
ITERATION_WINDOW = 20  # --at-iter: over the 20 iterations up to each count
TIME_WINDOW = 60.0  # --at-min: over the iterations of the minute up to each time (seconds)
# (title, overall column, per-group key, scale)
PANELS = (
    ("success rate (%): lifted 5 cm, held 3 s", "train/success_rate", "success_rate", 100.0),
    ("episode return", "train/episode_return", None, 1.0),
    ("lift height (cm, episode max)", "train/lift_height", "lift_height", 100.0),
    ("alpha_mimic (episode mean)", "reward/alpha_mimic", "alpha_mimic", 1.0),
    ("r_o (episode mean)", "reward/r_o", "r_o", 1.0),
    ("squeeze at the lift's start (N, engaged links)", "train/squeeze", "squeeze", 1.0),
)


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Mean over the last `window` finite values (nan where there are none yet)."""
    out = np.full(len(y), np.nan)
    for i in range(len(y)):
        w = y[max(0, i - window + 1) : i + 1]
        w = w[np.isfinite(w)]
        if len(w):
            out[i] = w.mean()
    return out


X_AXES = {  # --x: metrics column, scale, offset (a row's iteration is its index: +1 counts those done), label
    "steps": ("env_steps", 1e6, 0.0, "environment steps (millions)"),
    "iterations": ("iteration", 1.0, 1.0, "PPO iterations done"),
    "time": ("time_s", 60.0, 0.0, "training time (minutes, summed over resumes)"),
}


def plot_curve(runs: list[Path], out: Path, window: int = 10, title: str = "", x_axis: str = "steps") -> Path:
    """Write a PNG of each run's learning curves (PANELS) against env steps, PPO iterations or training time
    (`x_axis`): iterations compare runs of different batches at equal policy updates, time at equal budget."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(15, 7.5), constrained_layout=True)
    axes = axes.ravel()
    drawn = set()  # the panels some run has data for (runs older than a metric lack it)
    x_key, x_scale, x_offset, x_label = X_AXES[x_axis]
    for run in runs:
        run = Path(run)
        m = read_metrics(run)
        x = m[x_key] / x_scale + x_offset
        color = None
        for ax, (_t, key, group_key, scale) in zip(axes, PANELS, strict=True):
            if key in m:
                y = m[key] * scale
                (line,) = ax.plot(x, smooth(y, window), label=run.name, color=color)
                color = line.get_color()
                ax.plot(x, y, color=color, alpha=0.2, linewidth=0.8)
                drawn.add(ax)
            for g, style in zip(GROUPS, ("--", ":"), strict=True):
                col = f"group/{g}/{group_key}"
                if group_key and col in m:
                    ax.plot(x, smooth(m[col] * scale, window), color=color, linestyle=style, linewidth=1.0,
                            label=f"{run.name} ({g} digits)")  # fmt: skip
        cfg = run / "config.json"
        if cfg.exists():
            for inv in json.loads(cfg.read_text()).get("invocations", [])[1:]:
                i = inv["start_iteration"]
                if 0 < i <= len(x):
                    for ax in axes[: len(PANELS)]:
                        ax.axvline(x[i - 1], color=color, linestyle=":", linewidth=0.8)
    for ax, (t, *_r) in zip(axes, PANELS, strict=True):
        ax.set(xlabel=x_label)
        ax.set_title(f"{t}; mean of {window} iterations", fontsize=9)
        ax.grid(alpha=0.3)
        if ax not in drawn:
            ax.text(0.5, 0.5, "not in these runs' metrics", ha="center", va="center", transform=ax.transAxes)
    axes[0].set_ylim(0, 100)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def benchmark_row(run: Path, window: int = 50) -> dict[str, float]:
    """The learnability benchmark's row of a run: means over its last `window` iterations.

    Overall columns are per-iteration means; per-group success is episode-weighted (groups see few
    episodes per iteration)."""
    m = read_metrics(run)

    def mean(key: str) -> float:
        v = m.get(key)
        if v is None:
            return math.nan
        v = v[-window:]
        v = v[np.isfinite(v)]
        return float(v.mean()) if len(v) else math.nan

    groups = window_means(MetricsTable.read(run).rows, "group", window)
    nan = dict.fromkeys(("success_rate", "lift_height", "alpha_mimic", "squeeze"), math.nan)

    row = {"iterations": int(m["iteration"][-1]) + 1, "env_steps": float(m["env_steps"][-1])}
    for k in ("success_rate", "lift_height", "precision", "mje", "episode_return", "squeeze"):
        row[k] = mean(f"train/{k}")
    row["alpha_mimic"] = mean("reward/alpha_mimic")
    for g in GROUPS:
        means = groups.get(g, nan)
        row[f"success_{g}"] = means["success_rate"]
        row[f"lift_{g}"] = means["lift_height"]
        row[f"alpha_mimic_{g}"] = means["alpha_mimic"]
        row[f"squeeze_{g}"] = means["squeeze"]
    return row


def success_at(
    run: Path, at: list[float], width: float | None = None, axis: str = "env_steps"
) -> list[dict[str, float]]:
    """Success at equal samples, so that runs of different throughput compare: for each env-step count in
    `at`, the episode-weighted success over the iterations that end in the `width` steps before it,
    overall and per finger group (nan where the run has not reached that count). With axis="iteration",
    `at` and `width` count PPO iterations done instead (equal policy updates, whatever the batch); with
    axis="time_s", seconds of training summed over resumes (equal budget)."""
    rows = MetricsTable.read(run).rows
    if width is None:
        width = {"iteration": ITERATION_WINDOW, "time_s": TIME_WINDOW}.get(axis, STEP_WINDOW)
    pos = (lambda r: r["iteration"] + 1) if axis == "iteration" else (lambda r: r[axis])
    out = []
    for x in at:
        sel = [r for r in rows if x - width < pos(r) <= x] if pos(rows[-1]) >= x else []
        n = np.array([r.get("train/episodes", 0.0) for r in sel])
        rate = np.array([r.get("train/success_rate", math.nan) for r in sel])
        ok = np.isfinite(rate) & (n > 0)
        mean = float((rate[ok] * n[ok]).sum() / n[ok].sum()) if ok.any() else math.nan
        row = {axis: x, "success_rate": mean}
        groups = window_means(sel, "group", len(sel)) if sel else {}
        for g in GROUPS:
            row[f"success_{g}"] = groups.get(g, {}).get("success_rate", math.nan)
        out.append(row)
    return out


def success_at_table(runs: list[Path], at: list[float], axis: str = "env_steps") -> str:
    """Markdown: one row per run, one column per sample count (or iteration count), success (2-3 / 4-5)."""
    pct = lambda x: "-" if not math.isfinite(x) else f"{100 * x:.1f}"  # noqa: E731
    unit = {"iteration": lambda x: f"{x:g} iterations", "time_s": lambda x: f"{x / 60:g} min"}
    cols = [unit.get(axis, lambda x: f"{x / 1e6:g} M steps")(x) for x in at]
    head = "| run | " + " | ".join(cols) + " |\n|---" + "|---:" * len(at) + "|"
    lines = [head]
    for run in runs:
        cells = [f"{pct(r['success_rate'])} ({pct(r['success_2-3'])} / {pct(r['success_4-5'])})"
                 for r in success_at(Path(run), at, axis=axis)]  # fmt: skip
        lines.append(f"| {Path(run).name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def benchmark_table(runs: list[Path], window: int = 50) -> str:
    """Markdown rows of benchmark_row for each run."""
    head = ("| run | M steps | success | 2-3 | 4-5 | lift cm (2-3 / 4-5) | alpha_mimic (2-3 / 4-5) "
            "| squeeze N (2-3 / 4-5) | precision | MJE |\n" + "|---" + "|---:" * 9 + "|")  # fmt: skip
    lines = [head]
    pct = lambda x: "-" if not math.isfinite(x) else f"{100 * x:.1f} %"  # noqa: E731
    num = lambda x, d=2: "-" if not math.isfinite(x) else f"{x:.{d}f}"  # noqa: E731
    for run in runs:
        r = benchmark_row(Path(run), window)
        cm = lambda k, r=r: num(100 * r[k], 1)  # noqa: E731
        lift = f"{cm('lift_height')} ({cm('lift_2-3')} / {cm('lift_4-5')})"
        mimic = f"{num(r['alpha_mimic'])} ({num(r['alpha_mimic_2-3'])} / {num(r['alpha_mimic_4-5'])})"
        sq = f"{num(r['squeeze'], 1)} ({num(r['squeeze_2-3'], 1)} / {num(r['squeeze_4-5'], 1)})"
        lines.append(
            f"| {Path(run).name} | {r['env_steps'] / 1e6:.1f} | {pct(r['success_rate'])} "
            f"| {pct(r['success_2-3'])} | {pct(r['success_4-5'])} | {lift} | {mimic} | {sq} "
            f"| {num(r['precision'])} | {num(r['mje'])} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--out", type=Path, default=Path("curve.png"))
    p.add_argument("--window", type=int, default=10)
    p.add_argument("--title", default="")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--table", action="store_true", help="print the benchmark rows (last 50 iterations)")
    what.add_argument("--at", default="", help="success at these M env steps (0.1 M windows)")
    what.add_argument("--at-iter", default="", help=f"success at these PPO iteration counts "
                      f"({ITERATION_WINDOW}-iteration windows)")  # fmt: skip
    what.add_argument("--at-min", default="", help="success at these minutes of training, summed over "
                      f"resumes ({TIME_WINDOW:g}-second windows)")  # fmt: skip
    p.add_argument("--x", choices=tuple(X_AXES), default="steps", help="the figure's x axis (with --out)")
    a = p.parse_args(argv)
    if a.at:
        print(success_at_table(a.runs, [float(x) * 1e6 for x in a.at.split(",")]))
        return
    if a.at_iter:
        print(success_at_table(a.runs, [float(x) for x in a.at_iter.split(",")], axis="iteration"))
        return
    if a.at_min:
        print(success_at_table(a.runs, [float(x) * 60 for x in a.at_min.split(",")], axis="time_s"))
        return
    if a.table:
        print(benchmark_table(a.runs))
        return
    print(plot_curve(a.runs, a.out, a.window, a.title, a.x))


if __name__ == "__main__":
    main()
