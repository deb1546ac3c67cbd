"""The sweep's report: ``summary.json`` and a self-contained ``report.html`` with its figures.

:func:`write_sweep_report` reads a sweep folder's results, writes the summary
(:func:`~elbowroom.sweep.summary.summarize`) as ``summary.json`` and an HTML page
holding the tables per controller and family and three figures (matplotlib,
Agg, embedded as base64 PNG, so the page is one file): success rate by family
and controller with its 95 % interval, the clearance CDF per controller, and the
end-effector error against the clearance of every run.
"""

from __future__ import annotations

import base64
import html
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from elbowroom.sweep.store import ResultStore
from elbowroom.sweep.summary import summarize

__all__ = ["FIGURES", "sweep_figures", "write_sweep_report"]

#: The report's figures: file stem -> caption.
FIGURES = {
    "success": "Success rate by family and controller (bars: 95 % Wilson interval)",
    "clearance_cdf": "Clearance: the fraction of runs whose minimum distance is below x",
    "error_vs_clearance": "Largest end-effector error while moving against the run's minimum distance",
}


def _png(fig: Any) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def sweep_figures(
    rows: Sequence[Mapping[str, Any]], summary: Mapping[str, Any]
) -> dict[str, bytes]:
    """The figures of :data:`FIGURES` as PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    controllers: list[str] = list(summary["controllers"])
    families: list[str] = list(summary["families"])
    colours = {c: plt.get_cmap("tab10")(i % 10) for i, c in enumerate(controllers)}
    out: dict[str, bytes] = {}

    fig, ax = plt.subplots(
        figsize=(max(6.0, 1.2 * len(families) * max(1, len(controllers)) / 3), 4)
    )
    width = 0.8 / max(1, len(controllers))
    for i, c in enumerate(controllers):
        xs, ys, lo, hi = [], [], [], []
        for j, f in enumerate(families):
            g = summary["groups"][c].get(f)
            if g is None:
                continue
            xs.append(j + (i - (len(controllers) - 1) / 2) * width)
            ys.append(g["success_rate"])
            lo.append(g["success_rate"] - g["success_ci95"][0])
            hi.append(g["success_ci95"][1] - g["success_rate"])
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, label=c, color=colours[c])
    ax.set_xticks(range(len(families)), families)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.legend(
        fontsize="small",
        ncol=min(4, len(controllers)),
        loc="upper center",
        bbox_to_anchor=(0.5, -0.12),
    )
    ax.grid(axis="y", alpha=0.3)
    out["success"] = _png(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for c in controllers:
        d = np.sort(
            [
                r["min_distance_m"] * 1e3
                for r in rows
                if r["controller"] == c and r["min_distance_m"] is not None
            ]
        )
        if d.size:
            x = np.concatenate([d[:1], d])
            y = np.arange(d.size + 1) / d.size  # 0 below the first run, 1 from the last
            ax.step(x, y, where="post", label=c, color=colours[c])
    ax.axvline(0.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("minimum distance over the run [mm] (< 0: penetration)")
    ax.set_ylabel("fraction of runs")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3)
    out["clearance_cdf"] = _png(fig)

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for c in controllers:
        pts = [
            (r["min_distance_m"] * 1e3, r["ee_error_dynamic_max_m"] * 1e3)
            for r in rows
            if r["controller"] == c
            and r["min_distance_m"] is not None
            and r["ee_error_dynamic_max_m"] is not None
        ]
        if pts:
            clear, err = np.array(pts).T
            ax.scatter(clear, np.maximum(err, 1e-6), s=14, alpha=0.7, label=c, color=colours[c])
    ax.axvline(0.0, color="k", lw=0.8, ls="--")
    ax.set_yscale("log")
    ax.set_xlabel("minimum distance [mm]")
    ax.set_ylabel("largest EE error while moving [mm]")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3, which="both")
    out["error_vs_clearance"] = _png(fig)
    return out


def _fmt(value: Any, scale: float = 1.0, spec: str = ".1f") -> str:
    if value is None:
        return "-"
    return format(float(value) * scale, spec)


#: Table columns: heading, key, scale, format.
TABLE = (
    ("runs", "runs", 1.0, ".0f"),
    ("success %", "success_rate", 100.0, ".1f"),
    ("95 % CI [%]", None, 100.0, ".1f"),
    ("collision %", "collision_rate", 100.0, ".1f"),
    ("clearance p1 [mm]", "clearance_p1_m", 1e3, ".1f"),
    ("p5 [mm]", "clearance_p5_m", 1e3, ".1f"),
    ("p50 [mm]", "clearance_p50_m", 1e3, ".1f"),
    ("EE err p50 [mm]", "ee_error_dynamic_p50_m", 1e3, ".3f"),
    ("EE err p95 [mm]", "ee_error_dynamic_p95_m", 1e3, ".3f"),
    ("emergency [s]", "emergency_time_mean_s", 1.0, ".2f"),
    ("step [us]", "step_us_median", 1.0, ".0f"),
)


def table_rows(summary: Mapping[str, Any]) -> list[list[str]]:
    """The summary as text cells: controller, family, then :data:`TABLE`'s columns."""
    out = []
    for c in summary["controllers"]:
        for f, g in summary["groups"][c].items():
            cells = [c, f]
            for _, key, scale, spec in TABLE:
                if key is None:
                    lo, hi = g["success_ci95"]
                    cells.append(f"{lo * scale:.1f}-{hi * scale:.1f}")
                else:
                    cells.append(_fmt(g[key], scale, spec))
            out.append(cells)
    return out


def _html(summary: Mapping[str, Any], figures: Mapping[str, bytes]) -> str:
    meta = summary["meta"]
    head = ["controller", "family", *(h for h, *_ in TABLE)]
    rows = "\n".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>"
        for cells in table_rows(summary)
    )
    missing = "".join(
        f"<li><b>{html.escape(k)}</b>: {html.escape(v)}</li>"
        for k, v in summary["missing_controllers"].items()
    )
    figs = "\n".join(
        f'<figure><img alt="{html.escape(k)}" src="data:image/png;base64,'
        f'{base64.b64encode(png).decode()}"><figcaption>{html.escape(FIGURES[k])}</figcaption></figure>'
        for k, png in figures.items()
    )
    title = (
        f"sweep {meta.get('suite', '')} (n = {meta.get('n') or '-'}, seed {meta.get('seed', '')})"
    )
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em; color: #222; }}
table {{ border-collapse: collapse; font-size: 0.9em; }}
td, th {{ border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }}
td:nth-child(-n+2), th:nth-child(-n+2) {{ text-align: left; }}
figure {{ display: inline-block; margin: 1em; }} img {{ max-width: 100%; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<p>{summary["cases"]} cases, {summary["runs"]} runs; elbowroom {html.escape(meta.get("elbowroom_version", ""))},
created {html.escape(meta.get("created", ""))}. Success: an avoidable case completes with no contact;
an unavoidable one completes after a protective stop, with no contact.</p>
{"<p>Controllers not run:</p><ul>" + missing + "</ul>" if missing else ""}
<table><tr>{"".join(f"<th>{html.escape(h)}</th>" for h in head)}</tr>
{rows}
</table>
{figs}
</body></html>
"""


def write_sweep_report(folder: str | Path) -> tuple[dict[str, Any], dict[str, Path]]:
    """Write ``summary.json`` and ``report.html`` into the sweep folder: (summary, paths)."""
    with ResultStore.read(folder) as store:
        rows = store.rows()
        summary = summarize(rows, store.meta(), store.missing_controllers())
        where = store.path.parent
    paths = {"summary": where / "summary.json", "report": where / "report.html"}
    paths["summary"].write_text(json.dumps(summary, indent=2, sort_keys=True) + "\n", "utf-8")
    figures = sweep_figures(rows, summary) if rows else {}
    paths["report"].write_text(_html(summary, figures), "utf-8")
    return summary, paths
