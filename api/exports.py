"""Exports computed from a stored `imugait.result/1` JSON: CSV of the series, an OpenSim motion
file (.mot) of the joint angles, and a PDF report (reportlab) with the stored figures."""

from __future__ import annotations

import csv
import io
import math
from typing import Any
from xml.sax.saxutils import escape  # reportlab Paragraphs take markup: a message is text

# The model's coordinates carry OpenSim's names (gait2dc.md §1-2); angles in the model's signs.
MOT_COLUMNS = {
    "angle_trunk": "pelvis_tilt",
    "angle_hip_r": "hip_flexion_r",
    "angle_knee_r": "knee_angle_r",
    "angle_ankle_r": "ankle_angle_r",
    "angle_hip_l": "hip_flexion_l",
    "angle_knee_l": "knee_angle_l",
    "angle_ankle_l": "ankle_angle_l",
}


def numeric_series(data: dict[str, Any]) -> dict[str, tuple[str, list[float]]]:
    """{name: (unit, values)} for every series that is one number per node."""
    out = {}
    for name, s in (data.get("series") or {}).items():
        if not isinstance(s, dict):
            continue
        values = s.get("values")
        if isinstance(values, list) and values and all(isinstance(v, int | float) for v in values):
            out[name] = (str(s.get("unit", "")), [float(v) for v in values])
    return out


def node_times(data: dict[str, Any], n: int) -> list[float]:
    """Node j lies at t = j/n · T (the target's sample times)."""
    duration = data.get("duration_s") or (data.get("trajectory") or {}).get("duration_s")
    if not duration:
        raise ValueError("the result has no duration_s")
    return [j * float(duration) / n for j in range(n)]


def _fmt(v: float) -> str:
    return "" if not math.isfinite(v) else repr(round(v, 10))


def to_csv(data: dict[str, Any]) -> str:
    series = numeric_series(data)
    if not series:
        raise ValueError("the result has no series")
    n = max(len(v) for _, v in series.values())
    times = node_times(data, n)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    names = sorted(series)
    w.writerow(["time_s"] + [f"{name} [{series[name][0]}]" if series[name][0] else name for name in names])
    for j in range(n):
        w.writerow([_fmt(times[j])] + [_fmt(series[k][1][j]) if j < len(series[k][1]) else "" for k in names])
    return buf.getvalue()


def to_mot(data: dict[str, Any], name: str = "imugait") -> str:
    series = numeric_series(data)
    cols = [(src, dst) for src, dst in MOT_COLUMNS.items() if src in series]
    if not cols:
        raise ValueError("the result has no joint-angle series")
    for src, _ in cols:
        if series[src][0] not in ("deg", "°"):
            raise ValueError(f"series {src} is in {series[src][0]!r}, expected deg")
    n = min(len(series[src][1]) for src, _ in cols)
    times = node_times(data, n)
    lines = [name, "version=1", f"nRows={n}", f"nColumns={len(cols) + 1}", "inDegrees=yes", "endheader",
             "\t".join(["time"] + [dst for _, dst in cols])]
    for j in range(n):
        lines.append("\t".join([f"{times[j]:.6f}"] + [f"{series[src][1][j]:.6f}" for src, _ in cols]))
    return "\n".join(lines) + "\n"


def _summary_rows(data: dict[str, Any]) -> list[tuple[str, str]]:
    conv = data.get("convergence") or {}

    def num(v, fmt="{:.4g}"):
        return fmt.format(v) if isinstance(v, int | float) else "–"

    rows = [
        ("converged", "yes" if conv.get("success") else "no"),
        ("solver status", str(conv.get("status", "–"))),
        ("iterations", num(conv.get("iterations"), "{}")),
        ("objective", num(conv.get("objective"))),
        ("wall time", num(conv.get("wall_time_s"), "{:.1f} s")),
        ("movement", str(data.get("movement", "–"))),
        ("cycle duration", num(data.get("duration_s"), "{:.3f} s")),
        ("speed", num(data.get("speed_m_s"), "{:.2f} m/s")),
        ("stride length", num(data.get("stride_length_m"), "{:.2f} m")),
    ]
    subject = data.get("subject") or {}
    if subject:
        rows.insert(0, ("subject", f"{subject.get('code', '–')}, {num(subject.get('height_m'), '{:.2f} m')}, "
                                   f"{num(subject.get('mass_kg'), '{:.1f} kg')}"))
    for side, phase in (data.get("phases") or {}).items():
        if isinstance(phase, dict):
            rows.append((f"stance / swing, {side}",
                         f"{num(phase.get('stance_pct'), '{:.1f}')} % / {num(phase.get('swing_pct'), '{:.1f}')} %"))
    return rows


def _validation_rows(data: dict[str, Any]) -> list[list[str]]:
    val = data.get("validation")
    if not isinstance(val, dict):
        return []
    rows = []
    items = val.get("variables", val) if isinstance(val.get("variables", val), dict) else {}
    for name, m in items.items():
        if isinstance(m, dict):
            rows.append([name] + [f"{m[k]:.3g}" if isinstance(m.get(k), int | float) else "–"
                                  for k in ("rho", "rmsd", "rrmsd")] + [str(m.get("unit", ""))])
    return rows


def to_pdf(data: dict[str, Any], figures: list[tuple[str, bytes]], title: str) -> bytes:
    """The printable report: summary, validation, the muscle table of the report page, every figure."""
    from reportlab.lib import colors
    from reportlab.lib.pagesizes import A4
    from reportlab.lib.styles import getSampleStyleSheet
    from reportlab.lib.units import cm
    from reportlab.lib.utils import ImageReader
    from reportlab.platypus import Image, PageBreak, Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle

    from web.views import caveat_items, muscle_rows  # the same tables as the report page

    styles = getSampleStyleSheet()
    buf = io.BytesIO()
    doc = SimpleDocTemplate(buf, pagesize=A4, title=title, author="imugait", leftMargin=2 * cm, rightMargin=2 * cm)
    grid = TableStyle([("GRID", (0, 0), (-1, -1), 0.4, colors.grey), ("FONTSIZE", (0, 0), (-1, -1), 9),
                       ("BACKGROUND", (0, 0), (0, -1), colors.whitesmoke)])
    story: list = [Paragraph(title, styles["Title"]), Paragraph("Summary", styles["Heading2"]),
                   Table(_summary_rows(data), colWidths=[5 * cm, 11 * cm], style=grid)]
    notes = caveat_items(data)
    if notes:
        story += [Spacer(1, 0.5 * cm), Paragraph("Read with care", styles["Heading2"])]
        story += [Paragraph(f"• {escape(c['message'])}", styles["BodyText"]) for c in notes]
    val = _validation_rows(data)
    if val:
        story += [Spacer(1, 0.5 * cm), Paragraph("Validation against the reference", styles["Heading2"]),
                  Table([["variable", "rho", "RMSD", "rRMSD", "unit"]] + val, style=grid, repeatRows=1)]
    muscles = muscle_rows(data)
    if muscles:
        keys = ("muscle", "side", "peak_force", "peak_activation", "mean_activation")
        story += [Spacer(1, 0.5 * cm), Paragraph("Muscles", styles["Heading2"]),
                  Table([["muscle", "side", "peak force (N)", "peak activation", "mean activation"]]
                        + [[row[k] for k in keys] for row in muscles], style=grid, repeatRows=1)]
    width = A4[0] - 4 * cm
    for name, png in figures:
        reader = ImageReader(io.BytesIO(png))
        w, h = reader.getSize()
        scale = min(width / w, (A4[1] - 7 * cm) / h)
        story += [PageBreak(), Paragraph(name.rsplit(".", 1)[0].replace("_", " "), styles["Heading2"]),
                  Image(io.BytesIO(png), width=w * scale, height=h * scale)]
    doc.build(story)
    return buf.getvalue()
