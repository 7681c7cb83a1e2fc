"""Figures of :mod:`runtime.traffic.phase` from its JSON record (matplotlib, Agg): the phase diagram and the
fundamental diagram with the hysteresis of the density sweeps."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def _side(data: dict) -> int:
    """+1: the jams lie below a_c; -1: above it (a law destabilised as its control grows)."""
    return int(data["metadata"]["constants"].get("control_side", 1))


def _binodal_curve(data: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a / a_c, h_jam, h_free) of the converged table, continued beyond its farthest point from a_c by the
    branch, with the critical point; increasing in a."""
    meta = data["metadata"]["constants"]
    table, side = data["binodal"], _side(data)
    farthest = max(-side * p["a"] for p in table)
    critical = {"a": meta["a_c"], "h_jam": meta["h_c"], "h_free": meta["h_c"]}
    rows = sorted([*table, *(p for p in data["branch"]["points"] if -side * p["a"] > farthest), critical],
                  key=lambda p: p["a"])
    a = np.array([p["a"] for p in rows]) / meta["a_c"]
    return a, np.array([p["h_jam"] for p in rows]), np.array([p["h_free"] for p in rows])


def plot_phase(data: dict, path: Path) -> Path:
    """a / a_c against h: exact binodal (branch and converged table), eq. (coex), the spinodal
    (eq. neutral); shaded: uniform flow unstable (a < a_n(h); a > a_n(h) for a law destabilised as its
    control grows), and metastable (stable, but inside the binodal, where a jam can coexist with it)."""
    meta = data["metadata"]
    a_c, h_c, amp = meta["constants"]["a_c"], meta["constants"]["h_c"], meta["constants"]["A"]
    side = _side(data)
    c = meta["constants"].get("control", "a")  # a law's control parameter
    fig, ax = plt.subplots(figsize=(8.4, 4.8))
    spin = data["spinodal"]
    h_s, a_s = np.array([p["h"] for p in spin]), np.array([p["a"] for p in spin]) / a_c
    a_t, hj_t, hf_t = _binodal_curve(data)
    if side == 1:
        a_top, a_bottom = max(1.02, float(np.nanmax(a_s)) + 0.02), max(0.0, float(a_t.min()) - 0.08)
    else:  # the spinodal's minimum is 1 at h_c: show it a little below, the jams above
        a_top, a_bottom = float(a_t.max()) + 0.08, min(0.98, float(np.nanmin(a_s)) - 0.02)
    hh, aa = np.meshgrid(h_s, np.linspace(a_bottom, a_top, 300))
    unstable = side * (np.interp(hh, h_s, a_s) - aa) > 0
    inside = (side * (1.0 - aa) >= 0) & (hh > np.interp(aa, a_t, hj_t, left=np.nan, right=np.nan)) & \
        (hh < np.interp(aa, a_t, hf_t, left=np.nan, right=np.nan))
    ax.contourf(hh, aa, unstable.astype(float), levels=[0.5, 1.5], colors=["tab:red"], alpha=0.12)
    ax.contourf(hh, aa, (inside & ~unstable).astype(float), levels=[0.5, 1.5], colors=["tab:orange"], alpha=0.35)
    ax.fill_between([], [], color="tab:red", alpha=0.12, label="uniform flow unstable")
    ax.fill_between([], [], color="tab:orange", alpha=0.35, label="metastable (stable uniform flow, jams possible)")
    ax.plot(h_s, a_s, color="tab:red", lw=1.2, label=f"spinodal ${c}_n(h)$, eq. (neutral)")
    branch = data["branch"]["points"]
    a_b = np.array([p["a"] for p in branch]) / a_c
    ax.plot([p["h_jam"] for p in branch], a_b, color="0.5", lw=0.8, label=f"branch (N = {branch[0]['N']})")
    ax.plot([p["h_free"] for p in branch], a_b, color="0.5", lw=0.8)
    table = data["binodal"]
    a_table = np.array([p["a"] for p in table]) / a_c
    ax.plot([p["h_jam"] for p in table], a_table, "k.", ms=5, label=r"binodal, exact ($N \to \infty$)")
    ax.plot([p["h_free"] for p in table], a_table, "k.", ms=5)
    ax.plot(hj_t, a_t, "k-", lw=1.1)
    ax.plot(hf_t, a_t, "k-", lw=1.1)
    eps = np.sqrt(np.linspace(0, side * (1 - (a_bottom if side == 1 else a_top)), 200))
    sign = "-" if side == 1 else "+"
    ax.plot(h_c - amp * eps, 1 - side * eps**2, "b--", lw=1, label=f"theory ${c}_c(1{sign}(h-h_c)^2/A^2)$, eq. (coex)")
    ax.plot(h_c + amp * eps, 1 - side * eps**2, "b--", lw=1)
    ax.plot([h_c], [1.0], "b*", ms=8)
    if data["branch"].get("collision"):
        ax.axhline(data["branch"]["collision"]["a"] / a_c, color="gray", ls=":", lw=1, label="branch end: a headway reaches 0")
    ax.set_xlim(0, float(hf_t.max()) + 0.4)
    ax.set_ylim(a_bottom, a_top)
    ax.set_xlabel("headway h")
    ax.set_ylabel(f"${c} / {c}_c$")
    ax.set_title(f"phase diagram: {meta['model']}")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_fundamental(data: dict, path: Path) -> Path:
    """q = rho w against rho: the uniform flow by stability, the jam line and the two sweeps
    (points joined in the order run); right, a zoom on the free side's hysteresis loop."""
    fd = data["fundamental"]
    meta = data["metadata"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    ring = data.get("ring_jams")  # a KdV law's record (runtime.law.jam_diagram): the jam of one ring, no binodal
    jam_label, free_name = ((f"jam line (one-jam wave, N = {ring['n_cars']})", "the ring's jam h_max") if ring
                            else ("jam line (binodal)", "binodal"))
    styles = {"stable": ("k", "-"), "metastable": ("tab:orange", "-"), "unstable": ("tab:red", ":")}
    uni = fd["uniform"]
    up, down = fd["sweep"]["up"], fd["sweep"]["down"]
    for ax in axes:
        for phase, (color, ls) in styles.items():
            rho = np.array([u["rho"] if u["phase"] == phase else np.nan for u in uni])
            ax.plot(rho, [u["q"] for u in uni], color=color, ls=ls, lw=1.5, label=f"uniform flow, {phase}")
        ax.plot(fd["jam_line"]["rho"], fd["jam_line"]["q"], "b-", lw=1.2, label=jam_label)
        ax.plot([r["rho"] for r in up], [r["q"] for r in up], "^-", color="tab:green", ms=4, mfc="none", lw=0.5,
                label="sweep, density up")
        ax.plot([r["rho"] for r in down], [r["q"] for r in down], "v-", color="tab:purple", ms=4, mfc="none", lw=0.5,
                label="sweep, density down")
        ax.set_xlabel(r"density $\rho = 1/h$")
        ax.set_ylabel(r"flux $q = \rho\, V_e(h)$" if meta["constants"].get("flow") == "V_e"
                      else r"flux $q = \rho\, U(h) V(h)$")
    h_free, s_hi = fd["binodal"]["h_free"], fd["spinodal"]["h_hi"]
    # the binodal's h_free lies beyond the spinodal's h_hi; a KdV law's ring jam may reach less far than it
    h_in, h_out, span = min(h_free, s_hi), max(h_free, s_hi), abs(h_free - s_hi)
    lo, hi = 1 / (h_out + 0.6 * span), 1 / max(h_in - 0.6 * span, 0.5 * h_in)
    near = [u["q"] for u in uni if lo <= u["rho"] <= hi] + [r["q"] for r in up + down if lo <= r["rho"] <= hi]
    axes[1].set_xlim(lo, hi)
    if near:
        pad = 0.1 * (max(near) - min(near)) + 1e-6
        axes[1].set_ylim(min(near) - pad, max(near) + pad)
    axes[1].axvline(1 / h_free, color="b", ls="--", lw=0.8)
    axes[1].axvline(1 / s_hi, color="tab:red", ls="--", lw=0.8)
    axes[1].set_title(f"free side: {free_name} " + r"$1/h_{free}$ (blue), spinodal (red)", fontsize=9)
    c = meta["constants"].get("control", "a")  # a law's control parameter
    axes[0].set_title(f"{meta['model']}, {c} = {fd['a']:.4g} ({fd['a'] / meta['constants']['a_c']:.3g} ${c}_c$), "
                      f"N = {fd['sweep']['n_cars']}", fontsize=9)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
