"""Small dependency-free SVG charts for the scripts' reports: side-by-side panels that
share an x axis (log or linear), one marker per point, optional lines, a legend.

    panels(path, [("fpr", "FPR (%)"), ("tpr", "TPR (%)")], series, "training pairs (log)")

A series is a dict: label, colour, marker ("circle", "square" or "triangle"), line
(join the points, in x order), points: a list of (x, {panel key: y}, annotation or None).
The file is written to PATH.tmp and renamed.
"""

import math
import os


def _ticks_log(lo, hi):
    ticks = []
    for t in range(int(math.floor(lo)), int(math.ceil(hi)) + 1):
        for m in (1, 2, 5):
            v = m * 10**t
            if lo <= math.log10(v) <= hi:
                ticks.append((v, f"{v / 1000:g}k" if v >= 1000 else f"{v:g}"))
    return ticks


def _marker(shape, x, y, colour):
    if shape == "square":
        return f'<rect x="{x - 4:.1f}" y="{y - 4:.1f}" width="8" height="8" fill="{colour}"/>'
    if shape == "triangle":
        return f'<path d="M{x:.1f},{y - 6:.1f} L{x + 5:.1f},{y + 4:.1f} L{x - 5:.1f},{y + 4:.1f} Z" fill="{colour}"/>'
    return f'<circle cx="{x:.1f}" cy="{y:.1f}" r="4" fill="{colour}"/>'


def panels(path, keys, series, x_label, log_x=True, x_ticks=None, title_suffix=""):
    width, pad = 380 * len(keys), 55
    per_row = max(1, int(width // 250))
    legend_rows = -(-len(series) // per_row)
    height = 320 + 14 * legend_rows
    panel_w = (width - (len(keys) + 1) * pad) / len(keys)
    xs = [p[0] for s in series for p in s["points"]]
    if log_x:
        lo, hi = math.log10(min(xs) / 1.5), math.log10(max(xs) * 1.5)
        fx = math.log10
        x_ticks = x_ticks or _ticks_log(lo, hi)
    else:
        span = max(xs) - min(xs) or 1.0
        lo, hi = min(xs) - 0.08 * span, max(xs) + 0.08 * span
        fx = float
        x_ticks = x_ticks or [(v, f"{v:g}") for v in sorted(set(xs))]

    def px(v, x0):
        return x0 + (fx(v) - lo) / (hi - lo) * panel_w

    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
        'font-family="sans-serif" font-size="11">',
        f'<rect width="{width}" height="{height}" fill="white"/>',
    ]
    top, bottom = 30, height - 56 - 14 * legend_rows
    for k, (key, title) in enumerate(keys):
        x0 = pad + k * (panel_w + pad)
        vals = [p[1][key] for s in series for p in s["points"] if key in p[1]]
        ylo, yhi = min(vals), max(vals)
        span = max(yhi - ylo, 0.5)
        ylo, yhi = ylo - 0.15 * span, yhi + 0.15 * span
        fmt = ".0f" if yhi - ylo > 50 else ".2f"

        def py(v):
            return bottom - (v - ylo) / (yhi - ylo) * (bottom - top)

        parts.append(
            f'<rect x="{x0:.1f}" y="{top}" width="{panel_w:.1f}" height="{bottom - top}" fill="none" stroke="#444"/>'
        )
        parts.append(f'<text x="{x0 + panel_w / 2:.1f}" y="18" text-anchor="middle">{title}{title_suffix}</text>')
        for v, text in x_ticks:
            x = px(v, x0)
            parts.append(f'<line x1="{x:.1f}" y1="{bottom}" x2="{x:.1f}" y2="{bottom + 4}" stroke="#444"/>')
            parts.append(f'<text x="{x:.1f}" y="{bottom + 16}" text-anchor="middle">{text}</text>')
        for i in range(5):
            v = ylo + (yhi - ylo) * i / 4
            y = py(v)
            parts.append(f'<line x1="{x0 - 4:.1f}" y1="{y:.1f}" x2="{x0:.1f}" y2="{y:.1f}" stroke="#444"/>')
            parts.append(f'<text x="{x0 - 6:.1f}" y="{y + 4:.1f}" text-anchor="end">{v:{fmt}}</text>')
        parts.append(f'<text x="{x0 + panel_w / 2:.1f}" y="{bottom + 32}" text-anchor="middle">{x_label}</text>')
        for s in series:
            pts = sorted((p for p in s["points"] if key in p[1]), key=lambda p: p[0])
            coords = [(px(p[0], x0), py(p[1][key]), p[2]) for p in pts]
            if s.get("line") and len(coords) > 1:
                d = " ".join(f"{x:.1f},{y:.1f}" for x, y, _ in coords)
                parts.append(f'<polyline points="{d}" fill="none" stroke="{s["colour"]}" stroke-width="1.5"/>')
            for x, y, note in coords:
                parts.append(_marker(s["marker"], x, y, s["colour"]))
                if note is not None:
                    parts.append(f'<text x="{x + 6:.1f}" y="{y - 5:.1f}" fill="{s["colour"]}">{note}</text>')
    for i, s in enumerate(series):
        x = pad + (i % per_row) * 250
        y = bottom + 50 + 14 * (i // per_row)
        parts.append(_marker(s["marker"], x, y - 4, s["colour"]))
        parts.append(f'<text x="{x + 9}" y="{y}">{s["label"]}</text>')
    parts.append("</svg>")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(parts) + "\n")
    os.replace(tmp, path)
