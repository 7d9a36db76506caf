"""A sweep's report page (``DIR/report.html``, in the style of ``wbc report``).

For each experiment, over its runs (every partner and variant): each
metric's median, p95 and worst (:func:`distribution`; for a distance, where
small is bad, the 5th percentile and the smallest), the number of runs with a
drop, a crush, a collision or a QP failure; with several variants, the same
per variant; each metric's distribution as a histogram and an empirical CDF
(one line per experiment, the issue's targets marked); the worst runs of each
experiment with their figures (re-run as ``wbc experiment``,
``DIR/worst/<experiment>-v<i>-p<seed>/``); and any run that failed.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from wbc.report import _cell, _img, _table, html_page
from wbc.sweep.results import SPEC, read_rows

#: metric -> (title, unit, scale from SI, small is bad, targets (SI) to mark)
METRICS: dict[str, tuple[str, str, float, bool, tuple[float, ...]]] = {
    "force_err_max_N": ("force error, max", "N", 1.0, False, (1.5, 2.5, 3.0)),
    "carried_force_err_max_N": ("force error once carried, max", "N", 1.0, False, ()),
    "force_err_rms_N": ("force error, rms", "N", 1.0, False, ()),
    "ee_dev_max_m": ("EE deviation, max", "mm", 1e3, False, (0.005,)),
    "min_obstacle_dist_m": ("closest obstacle", "mm", 1e3, True, (0.1,)),
    # (the EE pose task's |A q' - b|, m/s and rad/s together: docs/transport.md, "Metrics")
    "pose_residual_max": ("pose level's residual, max", "mm/s", 1e3, False, ()),
}
#: events counted per experiment: runs where it happened
EVENTS = ("dropped", "crushed", "collisions", "obstacle_box_contacts", "qp_failures",
          "joint_limit_violations")


def _values(rows: list[dict], key: str) -> np.ndarray:
    v = [float(r[key]) for r in rows if isinstance(r.get(key), (int, float))
         and not isinstance(r.get(key), bool) and not math.isnan(float(r[key]))]
    return np.asarray(v, dtype=float)


def distribution(values: np.ndarray, small_is_bad: bool = False) -> dict[str, float]:
    """``median``, ``p95`` and ``worst`` of ``values`` (linear interpolation
    between order statistics; where small is bad, p95 is the 5th percentile and
    worst the smallest); NaN for none.  An infinite value (no obstacle at
    all) counts as larger than any other."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"median": math.nan, "p95": math.nan, "worst": math.nan, "n": 0}
    big = np.finfo(float).max             # inf as the largest number: no inf - inf
    w = np.where(np.isposinf(v), big, v)

    def q(p: float) -> float:
        x = float(np.percentile(w, p))
        return math.inf if x >= 1e300 else x

    return {"median": q(50), "p95": q(5 if small_is_bad else 95),
            "worst": float(v.min() if small_is_bad else v.max()), "n": int(v.size)}


def event_count(rows: list[dict], key: str) -> int:
    """How many rows have event ``key`` (true, or a count > 0)."""
    return sum(1 for r in rows if r.get(key) and not (isinstance(r.get(key), float)
                                                     and math.isnan(r[key])))


def summary(rows: list[dict], experiments: list[str]) -> dict[str, dict]:
    """experiment -> {metric: distribution, event: count, "runs": n}."""
    out: dict[str, dict] = {}
    for exp in experiments:
        rs = [r for r in rows if r.get("experiment") == exp and "error" not in r]
        d: dict = {"runs": len(rs)}
        for k, (*_, small, _t) in METRICS.items():
            d[k] = distribution(_values(rs, k), small)
        for k in EVENTS:
            d[k] = event_count(rs, k)
        out[exp] = d
    return out


def _fmt(key: str, v: float) -> str:
    scale = METRICS[key][2]
    if v != v:
        return "–"
    if math.isinf(v):
        return "none" if v > 0 else "-inf"
    x = v * scale
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.1f}" if abs(x) >= 10 else f"{x:.2f}"


def _dist_table(groups: list[tuple[str, dict]]) -> str:
    keys = list(METRICS)
    head = "".join(f'<th colspan="3">{html.escape(METRICS[k][0])} ({METRICS[k][1]})</th>'
                   for k in keys)
    sub = "".join("<th>median</th><th>p95</th><th>worst</th>" for _ in keys)
    ev = "".join(f'<th rowspan="2">{html.escape(e.replace("_", " "))}</th>' for e in EVENTS)
    out = ["<table>", f'<thead><tr><th rowspan="2">experiment</th><th rowspan="2">runs</th>'
           f"{head}{ev}</tr><tr>{sub}</tr></thead>", "<tbody>"]
    for name, d in groups:
        cells = [f"<th>{name}</th><td>{d['runs']}</td>"]
        for k in keys:
            for q in ("median", "p95", "worst"):
                v = d[k][q]
                cls = ""
                if k.endswith("_max_N") and v == v:
                    cls = "ok" if v <= 1.5 else "warn" if v <= 3.0 else "bad"
                cells.append(f'<td class="{cls}">{_fmt(k, v)}</td>' if cls else
                             f"<td>{_fmt(k, v)}</td>")
        cells += [_cell(e, d[e]) for e in EVENTS]
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def distribution_figure(rows: list[dict], experiments: list[str], key: str,
                        path: Path) -> Path | None:
    """Histogram and empirical CDF of metric ``key``, one colour per
    experiment, the targets as dashed lines; None when no run has it finite."""
    from wbc.plotting import pyplot, save_figure

    plt = pyplot()
    title, unit, scale, small, targets = METRICS[key]
    data = [(e, _values([r for r in rows if r.get("experiment") == e], key) * scale)
            for e in experiments]
    data = [(e, v[np.isfinite(v)]) for e, v in data]
    data = [(e, v) for e, v in data if v.size]
    if not data:
        return None
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.4))
    lo = min(float(v.min()) for _, v in data)
    hi = max(float(v.max()) for _, v in data)
    bins = np.linspace(lo, hi if hi > lo else lo + 1e-9, 25)
    for e, v in data:
        ax1.hist(v, bins=bins, alpha=0.45, label=f"{e} ({v.size})")
        s = np.sort(v)
        ax2.step(s, np.arange(1, s.size + 1) / s.size, where="post", label=e)
    for t in targets:
        for ax in (ax1, ax2):
            ax.axvline(t * scale, color="0.3", ls="--", lw=0.8)
    ax1.set_xlabel(f"{title} ({unit})")
    ax1.set_ylabel("runs")
    ax2.set_xlabel(f"{title} ({unit})")
    ax2.set_ylabel("share of runs <= x")
    ax2.set_ylim(0, 1.02)
    ax1.legend(fontsize=7)
    ax2.grid(alpha=0.3)
    fig.suptitle(f"{title}: distribution over runs (dashed: targets)", fontsize=10)
    return save_figure(fig, path, dpi=90)


def write_sweep_report(folder: str | Path, out: str | Path | None = None,
                       mismatches: list[str] | None = None, link: bool = False) -> Path:
    """Write ``folder``'s report page (default ``folder/report.html``); see the
    module docstring.  ``mismatches``: determinism failures to show."""
    from wbc.errors import WbcError

    folder = Path(folder)
    try:
        spec = json.loads((folder / SPEC).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise WbcError(f"{folder / SPEC}: not a readable sweep spec ({exc}); is {folder} "
                       "a `wbc sweep --out` folder?") from None
    rows = read_rows(folder)
    out = Path(out) if out is not None else folder / "report.html"
    cfg = spec.get("config", {})
    experiments = [e for e in cfg.get("experiments", []) if any(
        r.get("experiment") == e for r in rows)]
    variants = spec.get("variants", [])
    total = len(variants) * len(cfg.get("experiments", [])) * len(cfg.get("partners", []))
    failed = [r for r in rows if "error" in r]
    title = f"wbc sweep: {spec.get('name', folder.name)}"
    seeds = cfg.get("partners", [])
    parts = [f"<h1>{html.escape(title)}</h1>",
             f'<p class="dim">{len(rows)} of {total} run(s) in <code>'
             f"{html.escape(str(folder / 'runs.jsonl'))}</code>; {len(failed)} failed. "
             f"Experiments x partners (seeds {html.escape(_seeds(seeds))}) x "
             f"{len(variants)} variant(s) of <code>{html.escape(str(spec.get('scenario')))}"
             "</code>. p95: the 95th percentile (a distance: the 5th); force errors "
             '<span class="ok">&le; 1.5 N</span>, <span class="warn">&le; 3 N</span>, '
             '<span class="bad">&gt; 3 N</span>.</p>']
    if len(rows) < total:
        parts.append(f'<p class="bad">incomplete: {total - len(rows)} run(s) missing '
                     "(interrupted? <code>wbc sweep ... --resume</code> runs them)</p>")
    if mismatches:
        parts.append('<p class="bad">not deterministic: '
                     + "; ".join(html.escape(m) for m in mismatches) + "</p>")
    S = summary(rows, experiments)
    parts += ["<h2>Distributions</h2>", _dist_table([(html.escape(e), S[e])
                                                      for e in experiments])]
    if len(variants) > 1:
        groups = []
        for v in variants:
            vr = [r for r in rows if r.get("variant") == v["index"]]
            for e, d in summary(vr, experiments).items():
                if d["runs"]:
                    label = ", ".join(f"{k}={json.dumps(x)}" for k, x in v["values"].items())
                    groups.append((f"{html.escape(e)} <span class=\"dim\">v{v['index']}: "
                                   f"{html.escape(label)}</span>", d))
        parts += ["<h2>Per variant</h2>", _dist_table(groups)]
    page_dir = out.resolve().parent
    for k in METRICS:
        f = distribution_figure(rows, experiments, k, folder / f"sweep_{k}.png")
        if f is not None:
            parts.append(_img(f, page_dir, link))
    parts.append(_worst_section(folder, rows, experiments, page_dir, link))
    if failed:
        parts += ["<h2>Failed runs</h2>", "<table><thead><tr><th>run</th><th>error</th></tr>"
                  "</thead><tbody>"]
        parts += [f"<tr><th>{html.escape(r['key'])}</th><td>{html.escape(r['error'])}</td>"
                  "</tr>" for r in failed[:50]]
        parts.append("</tbody></table>")
    out.write_text(html_page(title, parts), encoding="utf-8")
    return out


def _worst_section(folder: Path, rows: list[dict], experiments: list[str], page_dir: Path,
                   link: bool) -> str:
    wdir = folder / "worst"
    parts = ["<h2>The worst runs</h2>",
             '<p class="dim">Each experiment\'s largest force errors, re-run as <code>wbc '
             "experiment NAME --scenario variants/v&lt;i&gt;.yaml --seed S</code> for their "
             "figures.</p>"]
    keys = ("force_err_max_N", "carried_force_err_max_N", "ee_dev_max_m",
            "min_obstacle_dist_m", "dropped", "crushed", "collisions")
    for e in experiments:
        rs = sorted((r for r in rows if r.get("experiment") == e and "error" not in r),
                    key=lambda r: -float(r.get("force_err_max_N", 0.0)))[:5]
        if not rs:
            continue
        parts.append(f"<h3>{html.escape(e)}</h3>")
        parts.append(_table([(html.escape(f"partner {r['partner']}, v{r['variant']}"),
                              {k: r.get(k) for k in keys}) for r in rs], "run"))
        for r in rs:
            d = wdir / f"{e}-v{r['variant']}-p{r['partner']}"
            if d.is_dir():
                parts.extend(_img(p, page_dir, link) for p in sorted(d.glob("*.png")))
    return "\n".join(parts)


def _seeds(seeds: list[int]) -> str:
    if not seeds:
        return "none"
    s = sorted(seeds)
    if s == list(range(s[0], s[-1] + 1)):
        return f"{s[0]}-{s[-1]}" if len(s) > 1 else str(s[0])
    return ", ".join(map(str, s[:10])) + (", ..." if len(s) > 10 else "")
