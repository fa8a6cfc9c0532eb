"""``report.html``: one self-contained page (inline PNG, no external URL), numbers first.

Sections, in reading order: summary, anomalies, the pipe from above and the
side, diameter profile, unrolled wall, cross-sections, precision (pose σ,
segment diameters ± 2σ, weak directions), run metadata and configuration.
Everything is drawn from the run's files (:mod:`pipeslam.report.runfiles`),
so :func:`rebuild_report` redraws a finished run without re-running it.
"""

from __future__ import annotations

import html
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pipeslam.io.atomic import write_text
from pipeslam.report import plots
from pipeslam.report.runfiles import RunFiles, load_run

__all__ = ["SECTION_IDS", "clock_text", "rebuild_report", "render_html"]

SECTION_IDS = (
    "summary",
    "anomalies",
    "plan",
    "profile",
    "wall",
    "sections",
    "precision",
    "metadata",
)

_CSS = """body{font-family:sans-serif;margin:2em auto;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}
th{background:#eee}td.l,th.l{text-align:left}.big{font-size:1.6em;font-weight:bold}img{max-width:100%}
pre{background:#f6f6f6;padding:1em;overflow-x:auto;font-size:0.8em}section{margin-bottom:2em}"""

_CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images', imgs.length + '/' + ok);
});
</script>"""


def _mm(value: Any, digits: int = 1) -> str:
    return "–" if value is None or not np.isfinite(value) else f"{value * 1000:.{digits}f}"


def _img(b64: str, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def clock_text(deg: float) -> str:
    """``clock_deg`` (0 at 12 o'clock, clockwise looking along travel; 30° an hour) as ``"h:mm"``.

    Rounded to the minute first, so 179.99° reads 6:00, not 5:00.
    """
    minutes = round(deg * 2.0) % 720  # 720 minutes a turn: 2 per degree
    return f"{minutes // 60 or 12}:{minutes % 60:02d}"


_DETAILS = (
    ("bend_angle_deg", "angle", 1.0, 1, "°"),
    ("bend_radius_m", "radius", 1.0, 2, " m"),
    ("offset_m", "offset", 1000.0, 1, " mm"),
    ("deflection_deg", "deflection", 1.0, 2, "°"),
    ("open", "open", 1.0, 0, ""),
)


def _anomaly_rows(anomalies: list[dict[str, Any]]) -> str:
    rows = []
    for a in anomalies:
        extra = ", ".join(
            f"{label} {a[k] * scale:.{digits}f}{unit}"
            for k, label, scale, digits, unit in _DETAILS
            if a.get(k) is not None
        )
        rows.append(
            f"<tr><td class=l>{a['kind']}</td><td>{a['chainage_m']:.3f}</td><td>{a['clock_deg']:.0f} "
            f"({clock_text(a['clock_deg'])})</td><td>{_mm(a['depth_m'])}</td><td>{a['length_m']:.3f}</td>"
            f"<td>{a.get('width_deg', 0):.0f}</td><td class=l>{extra}</td></tr>"
        )
    head = (
        "<tr><th class=l>kind</th><th>chainage [m]</th><th>clock [deg]</th><th>depth [mm]</th>"
        "<th>length [m]</th><th>width [deg]</th><th class=l>details</th></tr>"
    )
    return f"<table>{head}{''.join(rows)}</table>" if rows else "<p>No anomaly found.</p>"


def _segment_rows(segments: list[dict[str, Any]]) -> str:
    rows = [
        f"<tr><td class=l>{s['kind']}</td><td>{s['start_m']:.2f}</td><td>{s['end_m']:.2f}</td>"
        f"<td>{_mm(s['diameter_m'], 2)}</td><td>{_mm(2 * s['sigma_m'] if s['sigma_m'] is not None else None, 2)}</td>"
        f"<td>{(s['ovality'] or 0) * 100:.2f}</td><td class=l>{s.get('source', '')}</td></tr>"
        for s in segments
    ]
    head = (
        "<tr><th class=l>segment</th><th>start [m]</th><th>end [m]</th><th>diameter [mm]</th>"
        "<th>±2σ [mm]</th><th>ovality [%]</th><th class=l>from</th></tr>"
    )
    return f"<table>{head}{''.join(rows)}</table>"


def _weak_text(run: RunFiles) -> str:
    """Which directions the data left weakest, from the median pose σ, and what constrains them."""
    _, trans, rot = plots.pose_sigmas(run)
    if not np.any(np.isfinite(trans)):
        return "<p>The method gave no pose covariance, so no statement about weak directions is possible.</p>"
    med_t, med_r = np.nanmedian(trans, axis=0), np.nanmedian(rot, axis=0)
    names_t, names_r = ("axial", "lateral", "vertical"), ("roll", "pitch", "yaw")
    weak_t, weak_r = names_t[int(np.argmax(med_t))], names_r[int(np.argmax(med_r))]
    why = {
        "axial": "a straight pipe's wall does not fix position along its axis; the wheel encoder does",
        "lateral": "the wall's sideways position was poorly seen (few or one-sided points)",
        "vertical": "the wall's vertical position was poorly seen (few or one-sided points)",
        "roll": "a round pipe does not fix rotation about its axis; gravity from the IMU does",
        "pitch": "the axis direction was short or poorly seen; IMU gravity and the wall's axis fix it",
        "yaw": "the axis direction was short or poorly seen; the gyro and the wall's axis fix it",
    }
    text = (
        f"<p>Median 1σ over the poses: position axial {_mm(med_t[0], 2)} mm, lateral {_mm(med_t[1], 2)} mm, "
        f"vertical {_mm(med_t[2], 2)} mm; attitude roll {np.degrees(med_r[0]):.3f}°, pitch "
        f"{np.degrees(med_r[1]):.3f}°, yaw {np.degrees(med_r[2]):.3f}°.</p>"
        f"<p>Weakest position direction: <b>{weak_t}</b> — {why[weak_t]}. Weakest attitude: <b>{weak_r}</b> — "
        f"{why[weak_r]}.</p>"
    )
    weak = run.keyframes.get("weak_information")
    ratio = (
        weak[:, 0] / np.maximum(weak[:, -1], 1e-300)
        if weak is not None and weak.size
        else np.zeros(0)
    )
    ratio = ratio[np.isfinite(ratio)]
    if ratio.size:
        text += (
            f"<p>Registration information (front end): smallest/largest eigenvalue ratio median "
            f"{np.median(ratio):.2e}, worst {np.min(ratio):.2e} over {ratio.size} keyframes "
            "(a ratio near 0 means the scans left one direction unconstrained).</p>"
        )
    return text


def render_html(run: RunFiles) -> str:
    """The whole page for one run (see module docstring)."""
    r = run.report
    cfg = yaml.safe_load(run.config_text) or {}
    rep = cfg.get("report", {})
    colormap, dev_range = rep.get("colormap", "cividis"), float(rep.get("deviation_range_m", 0.02))
    d = r["diameter"]
    counts = Counter(a["kind"] for a in r["anomalies"])
    ov = run.profile["ovality"]
    cap = run.profile["capacity_loss"]
    summary = (
        f"<p class=big>Diameter {_mm(d['value_m'], 2)} mm ± {_mm(d['precision_2sigma_m'], 2)} mm (2σ)</p>"
        "<table>"
        f"<tr><th class=l>RMSE against the fitted cylinders</th><td>{_mm(r['rmse_m'], 2)} mm</td></tr>"
        f"<tr><th class=l>distance travelled / poses</th><td>{r['distance_m']:.2f} m / {r['poses']}</td></tr>"
        f"<tr><th class=l>surveyed chainage</th><td>{r['chainage_span_m'][0]:.2f} … {r['chainage_span_m'][1]:.2f} m</td></tr>"
        f"<tr><th class=l>ovality median / max</th><td>{np.nanmedian(ov) * 100:.2f} % / {np.nanmax(ov) * 100:.2f} %</td></tr>"
        f"<tr><th class=l>largest capacity loss</th><td>{np.nanmax(cap) * 100:.1f} %</td></tr>"
        f"<tr><th class=l>anomalies</th><td>{len(r['anomalies'])} "
        f"({', '.join(f'{k}: {v}' for k, v in sorted(counts.items())) or 'none'})</td></tr>"
        f"<tr><th class=l>wall noise floor (grid 1σ)</th><td>{_mm(r['wall_noise_sigma_m'], 2)} mm</td></tr>"
        f"<tr><th class=l>method / mode / sensor</th><td>{r['method']} / {r['mode']} / {r['sensor']}</td></tr>"
        f"<tr><th class=l>runtime</th><td>{r['runtime_s']:.1f} s</td></tr></table>"
    )
    sections_png = plots.plot_sections(run)
    body = {
        "summary": ("Summary", summary),
        "anomalies": ("Anomalies", _anomaly_rows(r["anomalies"])),
        "plan": (
            "The pipe from above and from the side",
            _img(plots.plot_plan_side(run, colormap, dev_range), "plan"),
        ),
        "profile": (
            "Diameter, ovality and capacity along the pipe",
            _img(plots.plot_profile(run), "profile"),
        ),
        "wall": ("Unrolled wall", _img(plots.plot_wall(run, dev_range), "wall")),
        "sections": (
            "Cross-sections at the anomalies",
            _img(sections_png, "sections") if sections_png else "<p>No anomaly to cut.</p>",
        ),
        "precision": (
            "Precision",
            _img(plots.plot_precision(run), "precision")
            + _segment_rows(r["segments"])
            + _weak_text(run),
        ),
        "metadata": (
            "Run metadata and configuration",
            "<ul>"
            + "".join(f"<li>{html.escape(str(n))}</li>" for n in r.get("notes", []))
            + "</ul>"
            f"<pre>{html.escape(run.config_text)}</pre>",
        ),
    }
    parts = [
        f'<section id="{sid}"><h2>{title}</h2>{content}</section>'
        for sid, (title, content) in body.items()
    ]
    return (
        "<!DOCTYPE html><html><head><meta charset=utf-8><title>pipeslam report</title>"
        f"<style>{_CSS}</style></head><body><h1>Pipe inspection report</h1>{''.join(parts)}{_CHECK}</body></html>\n"
    )


def rebuild_report(run_dir: Path | str) -> Path:
    """Render ``run_dir/report.html`` again from the run's files alone; returns its path."""
    run = load_run(run_dir)
    return write_text(Path(run_dir) / "report.html", render_html(run))
