"""``wbc report DIR``: the experiments' metrics and figures on one HTML page.

:func:`find_results` walks ``DIR`` (the folder itself and its sub-folders, a
few levels deep) for result folders: every folder with a ``metrics.json``
written by ``wbc experiment`` (``{"experiment", "partners", "per_partner",
"worst", "figures"}``) or by ``wbc run`` (a flat mapping of metrics).
:func:`write_report` writes one page: a table with a row per result and a
column per metric (the worst partner for experiments), then a section per
result with its per-partner table, its PNG figures and links to any recorded
replays (``*.html``) in its folder.  By default the figures are embedded
(``data:`` URIs: the page is one file to mail or archive); ``link=True`` refers
to them by relative path instead (a smaller page that must stay beside them).

Cells are coloured where a value has a meaning: force errors against the
paper's ±3 N / ±5 N bands (green / amber / red); drops, crushes, collisions,
QP failures and joint-limit violations red when not zero.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from wbc.errors import WbcError

#: metric -> (column title, unit, scale from SI)
METRICS: dict[str, tuple[str, str, float]] = {
    "force_err_max_N": ("force error, max", "N", 1.0),
    "force_err_rms_N": ("force error, rms", "N", 1.0),
    "ee_dev_max_m": ("EE deviation, max", "mm", 1e3),
    "ee_dev_max_mm": ("EE deviation, max", "mm", 1.0),
    "min_obstacle_dist_m": ("closest obstacle", "mm", 1e3),
    "pose_residual_max": ("pose level's residual, max", "mm/s", 1e3),
    "push_yield_correlation": ("push / yield correlation", "", 1.0),
    "collisions": ("collisions", "", 1.0),
    "obstacle_box_contacts": ("obstacle struck the box", "", 1.0),
    "qp_failures": ("QP failures", "", 1.0),
    "joint_limit_violations": ("joint-limit violations", "", 1.0),
    "velocity_limit_violations": ("velocity-limit violations", "", 1.0),
    "dropped": ("dropped", "", 1.0),
    "crushed": ("crushed", "", 1.0),
}
#: the force error bands of the paper's figures (N)
BANDS = (3.0, 5.0)
MUST_BE_ZERO = ("collisions", "qp_failures", "joint_limit_violations",
                "velocity_limit_violations", "dropped", "crushed")
MAX_DEPTH = 3


@dataclass
class Result:
    """One result folder: its name, summary metrics, per-partner metrics, files."""

    folder: Path
    name: str
    summary: dict
    partners: dict[str, dict] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)
    replays: list[Path] = field(default_factory=list)
    #: why the result is incomplete (an interrupted run), else ""
    note: str = ""


def _load(metrics: Path) -> Result:
    try:
        data = json.loads(metrics.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise WbcError(f"{metrics}: not a readable metrics.json ({exc}); re-run the experiment "
                       "that wrote it") from None
    _check_metrics(metrics, data)
    folder = metrics.parent
    note = ""
    if "worst" in data:
        name = str(data.get("experiment", folder.name))
        summary, partners = dict(data["worst"]), dict(data.get("per_partner", {}))
        listed = [Path(f) for f in data.get("figures", [])]
        if data.get("complete") is False:
            planned = data.get("partners_planned") or []
            why = "interrupted" if data.get("interrupted") else \
                f"failed: {data['error']}" if data.get("error") else "still running or killed"
            note = f"incomplete ({why}): {len(partners)} of {len(planned) or '?'} partners"
    else:
        name = "main job" if (folder / "carry_stage.json").is_file() else folder.name
        summary = {k: v for k, v in data.items() if isinstance(v, (int, float, bool))}
        partners, listed = {}, []
    # figures: those listed (where they still are), then any other PNG in the folder
    figs = []
    for f in listed:
        p = f if f.is_absolute() else folder / f
        if not p.is_file():
            p = folder / f.name
        if p.is_file() and p not in figs:
            figs.append(p)
    figs += [p for p in sorted(folder.glob("*.png")) if p not in figs]
    replays = sorted(p for p in folder.glob("*.htm*") if p.name != "report.html")
    return Result(folder, name, summary, partners, figs, replays, note)


def _check_metrics(path: Path, data: object) -> None:
    """Refuse what is not a metrics.json of ``wbc experiment`` (``experiment``,
    ``per_partner`` and ``worst``: mappings of metrics) or of ``wbc run`` (a
    mapping with at least one known metric, each a number or a boolean)."""
    if not isinstance(data, dict):
        raise WbcError(f"{path}: not a wbc metrics.json (expected a JSON object of metrics, "
                       f"got {type(data).__name__})")
    if "worst" in data or "per_partner" in data:
        per = data.get("per_partner")
        ok = isinstance(data.get("experiment"), str) and isinstance(data.get("worst"), dict) \
            and isinstance(per, dict) and len(per) > 0 \
            and all(isinstance(v, dict) for v in per.values())
        if not ok:
            raise WbcError(f"{path}: not a wbc experiment's metrics.json (it needs "
                           "'experiment', and 'per_partner' and 'worst' mappings of metrics)")
        return
    known = [k for k in data if k in METRICS]
    bad = [k for k in known if not isinstance(data[k], (int, float, bool))]
    if not known or bad:
        what = f"'{bad[0]}' is not a number" if bad else \
            f"none of the known metrics ({', '.join(list(METRICS)[:4])}, ...)"
        raise WbcError(f"{path}: not a wbc metrics.json ({what}); give a folder written by "
                       "`wbc experiment` or `wbc run`")


def find_results(root: str | Path) -> list[Result]:
    """Every result folder under ``root`` (see the module docstring), sorted by path."""
    root = Path(root)
    if not root.is_dir():
        raise WbcError(f"{root}: no such folder; give the folder `wbc experiment --out` or "
                       "`wbc run --out` wrote to (or their parent)")
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        depth = len(Path(dirpath).relative_to(root).parts)
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".")) \
            if depth < MAX_DEPTH else []
        if "metrics.json" in filenames:
            found.append(_load(Path(dirpath) / "metrics.json"))
    if not found:
        raise WbcError(f"{root}: no metrics.json in it or in its sub-folders; run "
                       f"`wbc experiment NAME --out {root}/NAME` first")
    return found


# ------------------------------------------------------------------ formatting
def _title(key: str) -> str:
    if key in METRICS:
        t, unit, _ = METRICS[key]
        return f"{t} ({unit})" if unit else t
    return key.replace("_", " ")


def _cell(key: str, value) -> str:
    """A ``<td>`` for one metric value, coloured where it has a meaning."""
    cls = ""
    if isinstance(value, bool):
        text = "yes" if value else "no"
        if key in MUST_BE_ZERO:
            cls = "bad" if value else "ok"
    elif isinstance(value, (int, float)):
        scale = METRICS.get(key, ("", "", 1.0))[2]
        v = float(value) * scale
        if isinstance(value, int) and scale == 1.0:
            text = str(value)
        elif v != v:
            text = "–"
        elif abs(v) >= 100:
            text = f"{v:.0f}"
        elif abs(v) >= 10:
            text = f"{v:.1f}"
        else:
            text = f"{v:.2f}" if abs(v) >= 0.01 or v == 0 else f"{v:.2g}"
        if key in MUST_BE_ZERO:
            cls = "bad" if value else "ok"
        elif key.startswith("force_err"):
            cls = "ok" if v <= BANDS[0] else "warn" if v <= BANDS[1] else "bad"
    elif value is None:
        text = "–"
    else:
        text = str(value)
    return f'<td class="{cls}">{html.escape(text)}</td>' if cls else \
        f"<td>{html.escape(text)}</td>"


def _columns(rows: list[dict]) -> list[str]:
    keys: list[str] = []
    for r in rows:
        for k in r:
            if k not in keys:
                keys.append(k)
    order = list(METRICS)
    return sorted(keys, key=lambda k: (order.index(k) if k in order else len(order), k))


def _table(rows: list[tuple[str, dict]], head: str) -> str:
    cols = _columns([r for _, r in rows])
    out = ["<table>", "<thead><tr><th>" + html.escape(head) + "</th>"
           + "".join(f"<th>{html.escape(_title(c))}</th>" for c in cols) + "</tr></thead>",
           "<tbody>"]
    for name, r in rows:
        out.append("<tr><th>" + name + "</th>" + "".join(_cell(c, r.get(c)) for c in cols)
                   + "</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def _img(path: Path, page_dir: Path, link: bool) -> str:
    if link:
        src = html.escape(Path(os.path.relpath(path, page_dir)).as_posix())
    else:
        src = "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode()
    cap = html.escape(path.name)
    return f'<figure><img src="{src}" alt="{cap}"><figcaption>{cap}</figcaption></figure>'


def _anchor(r: Result, i: int) -> str:
    return f"r{i}-" + "".join(c if c.isalnum() else "-" for c in r.name)


def write_report(root: str | Path, out: str | Path | None = None, link: bool = False,
                 title: str | None = None) -> Path:
    """Write the report of every result under ``root``; return the page's path
    (default ``root/report.html``)."""
    root = Path(root)
    results = find_results(root)
    out = Path(out) if out is not None else root / "report.html"
    if out.suffix.lower() not in (".html", ".htm"):
        raise WbcError(f"the report is an HTML page: give a file name ending in .html "
                       f"(got {str(out)!r})")
    out.parent.mkdir(parents=True, exist_ok=True)
    page_dir = out.resolve().parent
    title = title or f"wbc report: {root.resolve().name}"
    rows = []
    for i, r in enumerate(results):
        rel = Path(os.path.relpath(r.folder.resolve(), root.resolve())).as_posix()
        label = html.escape(r.name) + (f' <span class="dim">{html.escape(rel)}</span>'
                                       if rel != "." else "") \
            + (' <span class="bad">(incomplete)</span>' if r.note else "")
        rows.append((f'<a href="#{_anchor(r, i)}">{label}</a>', r.summary))
    parts = [f"<h1>{html.escape(title)}</h1>",
             f'<p class="dim">{len(results)} result(s) under <code>{html.escape(str(root))}'
             f"</code>, {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')}. Experiments: the worst "
             "partner. Force errors from the F/T sensor against the expected force: "
             f'<span class="ok">&le; {BANDS[0]:g} N</span>, '
             f'<span class="warn">&le; {BANDS[1]:g} N</span>, '
             f'<span class="bad">&gt; {BANDS[1]:g} N</span>.</p>',
             _table(rows, "result")]
    for i, r in enumerate(results):
        parts.append(f'<section id="{_anchor(r, i)}"><h2>{html.escape(r.name)}</h2>'
                     f'<p class="dim"><code>{html.escape(str(r.folder))}</code></p>')
        if r.note:
            parts.append(f'<p class="bad">{html.escape(r.note)}</p>')
        if r.partners:
            parts.append(_table([(html.escape(k.replace("_", " ")), v)
                                 for k, v in r.partners.items()], "partner"))
        if r.replays:
            links = ", ".join(
                f'<a href="{html.escape(Path(os.path.relpath(p.resolve(), page_dir)).as_posix())}">'
                f"{html.escape(p.name)}</a>" for p in r.replays)
            parts.append(f"<p>Replays (meshcat, open in a browser): {links}</p>")
        parts.extend(_img(f, page_dir, link) for f in r.figures)
        parts.append("</section>")
    out.write_text(html_page(title, parts), encoding="utf-8")
    return out


def html_page(title: str, parts: list[str]) -> str:
    """A whole page in the report's style: ``title`` and the HTML ``parts``."""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font: 14px/1.45 system-ui, sans-serif; margin: 24px auto; max-width: 1180px;
       padding: 0 16px; color: #1d1d1f; }}
table {{ border-collapse: collapse; margin: 12px 0 20px; font-variant-numeric: tabular-nums; }}
th, td {{ border: 1px solid #d0d4da; padding: 4px 8px; text-align: right; }}
thead th {{ background: #f1f3f6; text-align: center; font-weight: 600; }}
tbody th {{ text-align: left; font-weight: 500; white-space: nowrap; }}
td.ok {{ background: #e3f5e6; }} td.warn {{ background: #fff0d6; }}
td.bad {{ background: #fbe0de; }}
span.ok {{ color: #1a8f30; }} span.warn {{ color: #c77800; }}
span.bad, p.bad {{ color: #c61a14; }}
.dim {{ color: #6b7280; font-weight: normal; }}
figure {{ display: inline-block; margin: 8px 12px 8px 0; vertical-align: top; }}
figure img {{ max-width: 560px; border: 1px solid #e5e7eb; }}
figcaption {{ color: #6b7280; font-size: 12px; }}
section {{ border-top: 1px solid #e5e7eb; margin-top: 24px; }}
a {{ color: #2563eb; text-decoration: none; }}
</style></head>
<body>
{chr(10).join(parts)}
</body></html>
"""
