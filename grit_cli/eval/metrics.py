"""The paper's metrics aggregated over trials: success rate, contact precision, mean joint error.

Per trial the environment measures them (grit_cli/task/episode.py): success (lifted at least
`success_height` and held `success_hold` seconds), precision (intended / all object contacts over
the holding steps; undefined without contact while holding) and MJE (mean over the holding steps;
undefined if the object was never held). Here every measurement MEASUREMENTS puts in the summaries
is aggregated as it says: success and lift height over all trials (a diverged trial counts as a
failure), precision and MJE over the trials where they are defined, failed as a count.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from grit_cli.eval.trials import Trials
from grit_cli.task.episode import MEASUREMENTS
from grit_cli.taxonomy.feix import CATEGORIES

SUMMARIZED = tuple(m for m in MEASUREMENTS if m.trial and m.summary)

ORACLE_TOP = 3  # the paper's oracle: the best 3 taxonomies of each category, averaged


@dataclasses.dataclass(frozen=True)
class Rates:
    """Aggregates over a group of trials, read as attributes (r.success, r.n_precision, r.failed):
    per SUMMARIZED measurement its mean (rates in 0..1, NaN where no trial defines it), with
    n_<name> the trials that define it where it is averaged over those, or its count."""

    n: int
    values: dict[str, float | int]

    def __getattr__(self, name: str) -> float | int:
        try:
            return self.__dict__["values"][name]
        except KeyError:
            raise AttributeError(f"Rates has no {name!r}") from None

    @classmethod
    def empty(cls) -> Rates:
        """The aggregates of no trial."""
        values: dict[str, float | int] = {}
        for m in SUMMARIZED:
            values[m.name] = 0 if m.summary == "count" else math.nan
            if m.summary == "rate" and m.mean == "defined":
                values[f"n_{m.name}"] = 0
        return cls(0, values)

    @property
    def ci95(self) -> tuple[float, float]:
        """Wilson 95 % interval of the success rate."""
        return wilson(self.success * self.n, self.n)

    def to_json(self) -> dict:
        d = {"n": self.n, **self.values}
        lo, hi = self.ci95
        d["success_ci95"] = [lo, hi]
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}


def wilson(k: float, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of k successes in n trials."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # exact at the edges: rounding would put the bound of 0 of n a hair above 0 (and above the rate)
    lo = 0.0 if k <= 0 else max(0.0, mid - half)
    hi = 1.0 if k >= n else min(1.0, mid + half)
    return (lo, hi)


def rates(t: Trials, mask: np.ndarray | None = None) -> Rates:
    """Success rate over all trials, precision and MJE over the trials that define them."""
    if mask is not None:
        t = t.select(mask)
    return _grouped(t, np.zeros(len(t), np.int64), 1)[0]


def _grouped(t: Trials, codes: np.ndarray, n: int) -> list[Rates]:
    """Rates of the trials with each code 0..n-1 (bincounts, so millions of trials take milliseconds)."""

    def count(sel=None, w=None):
        c = codes if sel is None else codes[sel]
        return np.bincount(c, weights=w, minlength=n)[:n]

    def div(a, b):
        return float(a / b) if b else math.nan

    cnt = count()
    columns: dict[str, list] = {}
    for m in SUMMARIZED:
        x = t[m.name].astype(np.float64)
        if m.summary == "count":
            columns[m.name] = [int(v) for v in count(w=x)]
        elif m.mean == "defined":
            ok = np.isfinite(x)
            total, defined = count(ok, x[ok]), count(ok)
            columns[m.name] = [div(total[i], defined[i]) for i in range(n)]
            columns[f"n_{m.name}"] = [int(v) for v in defined]
        else:
            total = count(w=x)
            columns[m.name] = [div(total[i], cnt[i]) for i in range(n)]
    return [Rates(int(cnt[i]), {k: v[i] for k, v in columns.items()}) for i in range(n)]


def category_order(t: Trials) -> list[str]:
    """The paper's categories first (those present), then any others (YCB's 'other') sorted."""
    codes, names = t.codes("category")
    present = {names[i] for i in np.flatnonzero(np.bincount(codes, minlength=len(names)))}
    return [c for c in CATEGORIES if c in present] + sorted(present - set(CATEGORIES))


def taxonomy_order(t: Trials) -> list[str]:
    """Taxonomies present, in the library order (Feix id order)."""
    codes, names = t.codes("taxonomy")
    present = set(np.flatnonzero(np.bincount(codes, minlength=len(names))).tolist())
    return [s for i, s in enumerate(names) if i in present]


def by(t: Trials, key: str, order: list[str] | None = None) -> dict[str, Rates]:
    """Rates per value of `key` (object, category, taxonomy or finger_group) that has trials."""
    codes, names = t.codes(key)
    rs = dict(zip(names, _grouped(t, codes, len(names)), strict=True))
    if order is None:
        order = {"category": category_order, "taxonomy": taxonomy_order}.get(key, lambda _: names)(t)
    return {v: rs[v] for v in order if v in rs and rs[v].n}


def matrix(t: Trials) -> dict[str, dict[str, Rates]]:
    """taxonomy -> category -> Rates (the paper's Table I)."""
    tax, tnames = t.codes("taxonomy")
    cat, cnames = t.codes("category")
    nc = len(cnames)
    cells = _grouped(t, tax * nc + cat, len(tnames) * nc)
    cats = [(c, cnames.index(c)) for c in category_order(t)]
    out = {}
    for s in taxonomy_order(t):
        i = tnames.index(s)
        out[s] = {c: cells[i * nc + j] for c, j in cats if cells[i * nc + j].n}
    return out


def best_worst(mx: dict[str, dict[str, Rates]]) -> dict[str, tuple[str, str, float]]:
    """Per category: (best taxonomy, worst taxonomy, spread best - worst in success rate)."""
    cats = {c for row in mx.values() for c in row}
    out = {}
    for c in sorted(cats):
        rs = {s: row[c].success for s, row in mx.items() if c in row}
        best, worst = max(rs, key=rs.get), min(rs, key=rs.get)
        out[c] = (best, worst, rs[best] - rs[worst])
    return out


@dataclasses.dataclass(frozen=True)
class Oracle:
    """The paper's upper bound: per category the mean success of its best `top` taxonomies."""

    per_category: dict[str, float]
    chosen: dict[str, list[str]]
    overall: float  # categories weighted by their trials per taxonomy (their share of objects)
    top: int


def oracle(t: Trials, top: int = ORACLE_TOP) -> Oracle | None:
    """Oracle selection from an `all` run's trials; None if fewer than `top` taxonomies were run."""
    mx = matrix(t)
    per, chosen, weight = {}, {}, {}
    for c in category_order(t):
        rs = sorted(((row[c].success, s) for s, row in mx.items() if c in row), reverse=True)
        if len(rs) < top:
            return None
        best = rs[:top]
        per[c] = float(np.mean([r for r, _ in best]))
        chosen[c] = [s for _, s in best]
        weight[c] = float(np.mean([mx[s][c].n for _, s in best]))
    total = sum(weight.values())
    overall = sum(per[c] * weight[c] for c in per) / total if total else math.nan
    return Oracle(per, chosen, overall, top)
