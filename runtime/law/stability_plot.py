"""The figure of a stability map (:mod:`runtime.law.stability_map`): stable and unstable regions over the parameters.

Two parameters: the width of the string-unstable headway band over the plane (hatched: stable at every
headway scanned; grey: no headway of the scan has an equilibrium speed there), the edge of the region where
part of the band is absolutely unstable in the road frame, and beside it the unstable density interval's ends
(veh per unit length) along the middle row. One
parameter: the unstable headway intervals against it, coloured by the convective / absolute split, the headways
without an equilibrium speed in grey.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

_COLOURS = {"convective_upstream_h": "tab:orange", "absolute_h": "tab:red", "convective_downstream_h": "tab:purple"}


def _widths(points: list[dict], key: str) -> np.ndarray:
    """The total width of the intervals ``key`` per point; nan where it failed or no headway has a uniform flow."""
    return np.array([sum(hi - lo for lo, hi in p.get(key) or []) if _has_flow(p) else np.nan for p in points])


def _has_flow(p: dict) -> bool:
    return "error" not in p and p.get("equilibrium_h") != []


def plot_map(record: dict, path: Path) -> None:
    """Write the figure of a stability_map.json record to path (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(record["grid"])
    points = record["points"]
    if len(names) == 2 and all(len(record["grid"][n]) > 1 for n in names):
        _plane(plt, record, names, points, path)
    else:
        _line(plt, record, names[0], points, path)


def _plane(plt, record: dict, names: list[str], points: list[dict], path: Path) -> None:
    xs, ys = (np.array(record["grid"][n]) for n in names)
    width = _widths(points, "string_unstable_h").reshape(len(xs), len(ys))
    absolute = _widths(points, "absolute_h").reshape(len(xs), len(ys))
    fig, (ax, ax_d) = plt.subplots(1, 2, figsize=(12, 4.8))
    shown = np.where(width > 0, width, np.nan)
    mesh = ax.pcolormesh(xs, ys, shown.T, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label="width of the string-unstable headway band")
    if np.any(width == 0):
        ax.contourf(xs, ys, (width == 0).T.astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
    no_flow = np.array([p.get("equilibrium_h") == [] for p in points]).reshape(len(xs), len(ys))
    if no_flow.any():
        ax.pcolormesh(xs, ys, np.where(no_flow, 1.0, np.nan).T, shading="nearest", cmap="Greys", vmin=0, vmax=2)
    if np.any(absolute > 0) and np.any(absolute == 0):
        ax.contour(xs, ys, (absolute > 0).T.astype(float), levels=[0.5], colors="r", linewidths=1.5)
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_title("unstable band (hatched: stable; grey: no equilibrium; red: absolute begins)", fontsize=9)
    mid = len(ys) // 2
    row = [points[i * len(ys) + mid] for i in range(len(xs))]
    for side, style in ((0, "v-"), (1, "^-")):
        vals = [p["string_unstable_density"][0][side] if p.get("string_unstable_density") else np.nan for p in row]
        ax_d.plot(xs, vals, style, ms=3, label=("lowest" if side == 0 else "highest") + " unstable density")
    ax_d.set_xlabel(names[0])
    ax_d.set_ylabel("density 1/h")
    ax_d.set_title(f"unstable density interval at {names[1]} = {ys[mid]:g}", fontsize=9)
    ax_d.legend(fontsize=8)
    fig.suptitle(f"{record['model']}: string stability of the uniform flow")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _line(plt, record: dict, name: str, points: list[dict], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4.8))
    xs = [p["parameters"][name] for p in points]
    step = 0.4 * (np.min(np.diff(sorted(set(xs)))) if len(set(xs)) > 1 else 1.0)
    labelled = set()
    h = record["headways"]
    for x, p in zip(xs, points, strict=True):
        domain = p.get("equilibrium_h")
        if "error" in p:
            ax.plot([x], [0.5 * (h["low"] + h["high"])], "kx", ms=8, label=None if "error" in labelled else "failed")
            labelled.add("error")
            continue
        gaps = ([(h["low"], h["high"])] if domain == [] else
                [(h["low"], domain[0]), (domain[1], h["high"])] if domain else [])
        for lo, hi in gaps:
            if hi > lo:
                ax.fill_between([x - step, x + step], lo, hi, color="0.8",
                                label=None if "none" in labelled else "no equilibrium")
                labelled.add("none")
        for key, colour in _COLOURS.items():
            for lo, hi in p.get(key) or []:
                ax.fill_between([x - step, x + step], lo, hi, color=colour, alpha=0.7,
                                label=None if key in labelled else key[:-2].replace("_", " "))
                labelled.add(key)
        for lo, hi in p.get("string_unstable_h") or []:
            ax.plot([x, x], [lo, hi], "k-", lw=0.8)
    ax.set_xlim(min(xs) - 1.25 * step, max(xs) + 1.25 * step)
    ax.set_ylim(h["low"], h["high"])
    ax.set_xlabel(name)
    ax.set_ylabel("headway h")
    ax.set_title(f"{record['model']}: unstable headways (black: string unstable; colours: the road-frame split)", fontsize=9)
    if labelled:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
