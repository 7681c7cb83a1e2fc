"""The exact phase diagram: the continued travelling waves, their N -> infinity plateaus (the
binodal) against long RK4 runs and against eq. (coex) near a_c, the spinodal, the
hysteresis of adiabatic density sweeps, the same record on every engine backend, and its
output folder (refused when foreign, left as it was when a run fails)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from runtime.cli import main
from runtime.traffic import continuation as C
from runtime.traffic import phase as P
from runtime.traffic.arclength import follow
from runtime.traffic.simulate import simulate
from tests.conftest import load_generated
from tests.support.numerics import central_differences

PAPER = load_generated("gov_paper")


def _binodal_at(mod, a: float, tol: float = 1e-11) -> P.BinodalPoint:
    """The N -> infinity plateaus at a (rings doubled from 64 cars until they change by < tol),
    solved directly from runtime.traffic.travelling's start."""
    return P.converge_in_n(C.start(mod, P.eps_of(mod, a), 64), tol=tol)


def test_jacobian_is_exact():
    """The Newton Jacobian (in f, v, h and a) against central finite differences."""
    wave = C.start(PAPER, 0.3, 16)
    eq = C.Equations(C.RingSystem(PAPER, 16, wave.p), np.array(wave.f), C.Closure.half_of(wave))
    y = np.concatenate([wave.f, [wave.v, wave.h]]) + 1e-3 * np.random.default_rng(0).standard_normal(wave.m + 2)
    jac, d_a = eq.jacobian(y, wave.a)
    numeric, numeric_a = central_differences(eq.value, y, wave.a)
    assert np.max(np.abs(jac - numeric)) < 1e-7
    assert np.max(np.abs(d_a - numeric_a)) < 1e-7


def test_refine_and_resize_keep_the_wave():
    """The same wave on a finer grid has the same plateaus (1e-12); on longer rings they converge
    (at 0.75 a_c: changes of 5e-5 from N = 64 to 96, 2e-9 from 128 to 160)."""
    w64 = C.start(PAPER, 0.5, 64)
    w128 = C.resize(w64, 128)
    pl = w128.plateaus()
    q = C.refine(w128, w128.p + 3).plateaus()
    assert abs(q.h_jam - pl.h_jam) < 1e-12 and abs(q.h_free - pl.h_free) < 1e-12
    change_64 = abs(C.resize(w64, 96).plateaus().h_jam - w64.plateaus().h_jam)
    change_128 = abs(C.resize(w128, 160).plateaus().h_jam - pl.h_jam)
    assert change_128 < 1e-8 < change_64
    assert w128.residual < 1e-10


def test_continuation_reaches_half_a_c_and_agrees_with_direct_solutions():
    """Pseudo-arclength from 0.96 a_c down to 0.48 a_c passes 0.8 and 0.5 a_c with one jam; the
    waves there equal the ones Newton finds directly from the theory's profile (to 1e-7: on 64
    cars the plateaus still depend on the jam fraction, which the two fix slightly differently,
    at 4e-8)."""
    targets = (0.8 * PAPER.A_C, 0.5 * PAPER.A_C)
    branch = follow(C.start(PAPER, 0.2, 64), 0.48 * PAPER.A_C, targets=targets)
    assert branch.stopped_by.startswith("reached") and not branch.folds
    assert all(w.plateaus().crossings == 2 for w in branch.points)
    assert branch.points[-1].p > branch.points[0].p  # the grid was refined as the kinks sharpened
    for a in targets:
        ours, theirs = branch.at[a], C.start(PAPER, P.eps_of(PAPER, a), 64)
        mine, other = ours.plateaus(), theirs.plateaus()
        assert abs(mine.h_jam - other.h_jam) < 1e-7 and abs(mine.h_free - other.h_free) < 1e-7
        assert abs(ours.v - theirs.v) < 1e-7


def test_plateaus_satisfy_the_chord_condition_and_converge_in_n():
    """v (h_free - h_jam) = w(h_free) - w(h_jam) in the limit; the plateaus stop changing with N."""
    pt = _binodal_at(PAPER, 0.8 * PAPER.A_C)
    assert abs(pt.chord_residual) < 1e-10
    assert pt.error < 1e-11
    first, last = pt.ladder[0], pt.ladder[-1]
    assert abs(first["h_jam"] - last["h_jam"]) > 1e-6  # N = 64 is not yet the infinite ring: the test sees N


def test_plateaus_do_not_depend_on_the_mean_headway():
    """A true binodal: the same plateaus (1e-8) with the jam filling 30 % or 70 % of a ring of 256 cars
    instead of half of it (measured at 0.8 a_c: 2e-9; a jam of 64 cars still differs by 1e-8)."""
    wave = C.resize(C.start(PAPER, P.eps_of(PAPER, 0.8 * PAPER.A_C), 64), 256)
    rows = P.mean_headway_independence(wave, fractions=(0.3, 0.7))
    assert len(rows) == 2 and rows[0]["h"] > wave.h > rows[1]["h"]
    for row in rows:
        assert abs(row["d_jam"]) < 1e-8 and abs(row["d_free"]) < 1e-8


def test_ov_binodal_is_symmetric():
    """OV (V = 1, U = tanh(h - 2) + tanh 2) is symmetric under h -> 4 - h: h_jam + h_free = 2 h_c."""
    mod = load_generated("ov_bando")
    pt = _binodal_at(mod, 0.7 * mod.A_C)
    assert abs(pt.h_jam + pt.h_free - 2 * mod.H_C) < 1e-10
    assert pt.h_free - pt.h_jam > 2 * mod.AMPLITUDE * P.eps_of(mod, 0.7 * mod.A_C)  # wider than eq. (coex)


@pytest.mark.slow
@pytest.mark.parametrize("fraction", [0.8, 0.5])
def test_binodal_against_long_rk4_runs(fraction, runslow):
    """RK4 (the project's simulator) from the theory's kink profile at h = h_c, run until steady:
    its plateau headways are the N -> infinity binodal (computed at another mean headway) to 1e-5.

    Default: N = 128, dt = 2^-4 (measured: 1.3e-7 at 0.8 a_c, 5e-7 at 0.5 a_c); --runslow also
    dt = 2^-5 over twice the time (the RK4 error falls 16 times; measured 6e-8, 3e-8: to 1e-6).
    (On 256 cars the theory's profile at 0.8 a_c breaks into two jams: its jam plateau, h_c - eps A,
    lies inside the spinodal.)
    """
    mod = PAPER
    a = fraction * mod.A_C
    eps = P.eps_of(mod, a)
    pt = _binodal_at(mod, a, tol=3e-6)  # N -> infinity to better than 1e-7 (exponential convergence)
    n_cars = 128
    r0 = np.array([mod.kink_headway(n, eps, n_cars / 4, 3 * n_cars / 4) for n in range(n_cars)]) - mod.H_C
    for dt, t_max, tol in [(2.0**-4, 8000.0, 1e-5)] + ([(2.0**-5, 16000.0, 1e-6)] if runslow else []):
        res = simulate(mod, n_cars, a=a, h=mod.H_C, dt=dt, t_max=t_max, init="state", state=(r0, np.zeros(n_cars)),
                       snapshot_interval=1000.0)
        (j1, f1), (j2, f2) = (P.lattice_plateaus(r, mod.H_C) for r in res.snapshots[-2:])
        assert abs(j2 - j1) < 1e-7 and abs(f2 - f1) < 1e-7  # steady
        assert abs(j2 - pt.h_jam) < tol and abs(f2 - pt.h_free) < tol
        assert abs(j2 - pt.theory_h_jam) > 1e-2  # far from the weakly nonlinear theory there


@pytest.mark.slow
@pytest.mark.parametrize("name", ["gov_paper", "gov_exp_back"])
def test_binodal_approaches_theory_with_an_eps_squared_deviation(name, runslow):
    """Near a_c the exact plateaus are h_c + c2 eps^2 -+ (A eps + c3 eps^3): the deviation from
    eq. (coex) is O(eps^2), a shift of the centre common to both plateaus.

    Measured (eps = 0.05 ... 0.2): gov_paper c2 = -0.179, power 2.006 between the two smallest
    eps; gov_exp_back c2 = -0.094. Default: eps = 0.14, 0.2, 0.28 (power to 0.1); --runslow:
    eps = 0.05 ... 0.2 (power to 0.02).
    """
    mod = load_generated(name)
    eps, tol = ((0.05, 0.07, 0.1, 0.14, 0.2), 0.02) if runslow else ((0.14, 0.2, 0.28), 0.1)
    nc = P.near_critical(mod, eps, tol=1e-11)
    fits = nc["fits"]
    assert abs(fits["centre"]["power_smallest"] - 2) < tol
    assert abs(fits["half_width"]["power_smallest"] - 3) < 2 * tol
    # both plateaus move by the same c2 eps^2: the leading deviation is the centre's
    c2 = fits["centre"]["c2"]
    assert abs(c2) > 0.05
    for row in nc["rows"]:
        assert abs(row["delta_jam"] / row["eps"] ** 2 - c2) < 1.5 * row["eps"]
        assert abs(row["delta_free"] / row["eps"] ** 2 - c2) < 1.5 * row["eps"]


def test_ov_deviation_is_order_eps_cubed():
    """For the symmetric OV model the centre does not move: the deviation from eq. (coex) is O(eps^3)."""
    nc = P.near_critical(load_generated("ov_bando"), (0.14, 0.2), tol=1e-11)
    assert nc["fits"]["centre"]["power"] is None
    assert abs(nc["fits"]["half_width"]["power_smallest"] - 3) < 0.1


def test_near_critical_fits_find_the_power_and_say_when_one_eps_has_none():
    """The fits of near_critical on rows made here: a deviation 0.3 eps^3 has power 3 and c3 = 0.3; a single eps has no
    power (it raised IndexError)."""
    eps = [0.05, 0.1, 0.2]
    keys = ("delta_jam", "delta_free", "centre", "half_width", "delta_a_jam", "delta_a_free")
    rows = [{"eps": e, "error": 1e-14, **{k: 0.3 * e**3 for k in keys}} for e in eps]
    fits = P.near_critical_fits(rows)["fits"]
    assert fits["centre"]["power"] == pytest.approx(3.0, abs=1e-12) and fits["centre"]["c3"] == pytest.approx(0.3, rel=1e-9)
    one = P.near_critical_fits(rows[:1])["fits"]["centre"]
    assert one["power"] is None and one["note"] == "one eps only: no power to fit"


def test_the_summary_of_a_record_with_a_spinodal_crossing_names_the_control():
    """The shipped gov_paper record (docs/phase) has a spinodal crossing; the summary's loop over the crossings reused the
    control's name, and its fundamental-diagram heading printed the crossing's dict instead of 'a'."""
    from runtime.traffic.phase_record import summary_markdown
    from tests.conftest import ROOT

    data = json.loads((ROOT / "docs" / "phase" / "gov_paper" / "phase_diagram.json").read_text(encoding="utf-8"))
    assert data["spinodal_crossings"]
    summary = summary_markdown(data)
    assert "## Fundamental diagram at a = 0.800 a_c" in summary
    assert "The spinodal crosses the binodal on the jam side at a = 0.725668 a_c (above it" in summary


def test_spinodal_is_where_the_uniform_flow_turns_unstable():
    """At the spinodal headways the largest growth rate of eq. (sigmapm) changes sign."""
    a = 0.8 * PAPER.A_C
    lo, hi = P.spinodal_headways(PAPER, a)
    theta = np.linspace(1e-3, math.pi, 3000)

    def growth(h: float) -> float:
        return max(PAPER.growth_rate(t, a, h).real for t in theta)

    assert lo < PAPER.H_C < hi
    for h, inside in ((lo - 0.01, False), (lo + 0.01, True), (hi - 0.01, True), (hi + 0.01, False)):
        assert (growth(h) > 0) == inside


@pytest.mark.slow
def test_density_sweeps_show_hysteresis(runslow):
    """Density up: the uniform flow survives into the metastable band and jams near the spinodal;
    density down: the jam survives beyond the spinodal towards h_free. Jammed states well inside
    the binodal (one or several jams) carry the flux of the jam line. (The jams that have just
    formed on the way up are still coarsening, up to 6e-3 off the line.)

    Default: 60 cars, 1500 time units per density, dh = 0.1; --runslow: 200 cars, 6000, dh = 0.05.
    """
    mod = PAPER
    a = 0.8 * mod.A_C
    pt = _binodal_at(mod, a)
    kw = {"n_cars": 200, "t_run": 6000.0, "dh": 0.05} if runslow else {"n_cars": 60, "t_run": 1500.0, "dh": 0.1}
    fd = P.fundamental_diagram(mod, a, pt, **kw)
    s_hi = fd["spinodal"]["h_hi"]
    hyst = fd["hysteresis"]
    up_onset, down_end = hyst["up_jammed_h"][1], hyst["down_jammed_h"][1]
    assert s_hi - 2 * kw["dh"] < up_onset < s_hi + 1e-9  # no jam before the spinodal on the way up
    assert down_end > s_hi + kw["dh"]  # hysteresis: the jam outlives the spinodal on the way down
    assert down_end < pt.h_free + 1e-9  # ... but not the binodal
    line = fd["jam_line"]
    slope = (line["q"][1] - line["q"][0]) / (line["rho"][1] - line["rho"][0])
    width = pt.h_free - pt.h_jam
    # the down sweep's jams (relaxed adiabatically), at least 20 cars per jam, inside the middle of the band
    jammed = [r for r in fd["sweep"]["down"] if r["jams"] > 0 and kw["n_cars"] / r["jams"] >= 20
              and pt.h_jam + 0.25 * width < r["h"] < pt.h_free - 0.25 * width]
    assert len(jammed) >= 3
    for r in jammed:  # measured: within 9e-5 (default) and 6e-5 (full) of the line, with 1 to 3 jams
        assert abs(r["q"] - (line["q"][0] + slope * (r["rho"] - line["rho"][0]))) < 1e-3


def test_cli_writes_phase_diagram(tmp_path):
    """`python -m runtime phase-diagram MODEL --a ... --out DIR`: the JSON contract and the figures."""
    mod = load_generated("ov_bando")
    a_values = [0.8 * mod.A_C, 0.6 * mod.A_C]
    code = main(["phase-diagram", "ov_bando", "--a", ",".join(f"{a:.12g}" for a in a_values), "--a-fundamental",
                 f"{a_values[0]:.12g}", "--sweep-n", "40", "--sweep-t", "400", "--quick", "--tol", "1e-5",
                 "--workers", "0", "--out", str(tmp_path)])
    assert code == 0
    data = json.loads((tmp_path / "phase_diagram.json").read_text())
    assert [round(p["a"], 9) for p in data["binodal"]] == [round(a, 9) for a in a_values]
    for p in data["binodal"]:
        assert p["h_jam"] < p["h_free"] and set(p) >= {"a", "h_jam", "h_free"}
    assert data["spinodal"] and set(data["spinodal"][0]) == {"h", "a"}
    assert {"uniform", "jam_line", "sweep"} <= set(data["fundamental"])
    assert data["metadata"]["model"] == "ov_bando" and data["metadata"]["sha256"] == mod.MODEL["sha256"]
    for fig in ("phase_diagram.png", "fundamental_diagram.png"):
        assert (tmp_path / fig).stat().st_size > 10_000
    meta = data["metadata"]
    assert meta["engine"]["backend"] == "in-process" and meta["seeds"] == {"sweep_up": 0, "sweep_down": 1}
    assert sorted(meta["files"]) == sorted(p.name for p in tmp_path.iterdir())  # and no staging folder left


# --- engine and outputs ---------------------------------------------------------------------------

QUICK_OV = {"sweep": {"n_cars": 40, "t_run": 400.0, "dh": 0.1}, "near_critical_eps": (0.14, 0.2), "tol": 1e-6}


def _quick_ov(out, **kw):
    """A small full phase diagram of ov_bando (two drags, short sweeps, two near-critical rows): ~3 s in-process."""
    mod = load_generated("ov_bando")
    return P.phase_diagram(mod, a_values=[0.8 * mod.A_C, 0.6 * mod.A_C], out=out, **{**QUICK_OV, **kw})


def _without_timings(x):
    """The record without its wall times and metadata (backend, seconds), as JSON text: floats as repr, so bitwise."""
    def strip(v):
        if isinstance(v, dict):
            return {k: strip(w) for k, w in v.items() if k not in ("seconds", "metadata")}
        return [strip(w) for w in v] if isinstance(v, list) else v
    return json.dumps(strip(x))


@pytest.mark.full  # the engine's bitwise sameness is held in the default tier by tests/runtime/core/test_engine.py
def test_record_is_bitwise_the_same_in_process_and_on_two_workers(tmp_path):
    """Binodal points, near-critical rows, mean-headway check and both density sweeps as engine tasks:
    in this process and on a LocalCluster of 2 workers, the same record bit for bit."""
    here = json.loads(_quick_ov(tmp_path / "inproc", workers=0).read_text())
    there = json.loads(_quick_ov(tmp_path / "local", workers=2).read_text())
    for record, backend, workers in ((here, "in-process", None), (there, "local", 2)):
        engine = record["metadata"]["engine"]
        assert {k: engine[k] for k in ("backend", "workers")} == {"backend": backend, "workers": workers}
        assert engine["jobs"] and all(j["reason"].startswith(f"workers={workers or 0}: ") for j in engine["jobs"])
    assert here["fundamental"]["sweep"]["down_start"] == "uniform"  # the two sweeps ran as two tasks
    assert here["near_critical"]["rows"] and here["mean_headway_independence"]["rows"]
    assert _without_timings(here) == _without_timings(there)


def test_down_sweep_starts_from_the_uniform_flow_only_where_it_is_the_only_state():
    """independent_sweeps: the densest headway must lie below both the jam plateau and the spinodal."""
    pt = _binodal_at(PAPER, 0.8 * PAPER.A_C, tol=1e-8)
    s_lo, _ = P.spinodal_headways(PAPER, 0.8 * PAPER.A_C)
    assert s_lo < pt.h_jam  # gov_paper at 0.8 a_c: the spinodal reaches beyond the jam plateau
    assert P.independent_sweeps(pt, s_lo - 0.01, s_lo)
    assert not P.independent_sweeps(pt, 0.5 * (s_lo + pt.h_jam), s_lo)  # outside the binodal, but unstable
    assert not P.independent_sweeps(pt, pt.h_jam + 0.01, s_lo)


def test_down_sweep_continues_the_up_sweep_where_the_dense_end_may_jam(monkeypatch):
    """Where independent_sweeps says no, the down sweep starts from the up sweep's end state (the
    sequential protocol), exactly as density_sweep chained by hand."""
    mod = load_generated("ov_bando")
    a = 0.8 * mod.A_C
    pt = _binodal_at(mod, a, tol=1e-6)
    from runtime.traffic import fundamental

    monkeypatch.setattr(fundamental, "independent_sweeps", lambda *args: False)
    fd = P.fundamental_diagram(mod, a, pt, n_cars=40, t_run=200.0, dh=0.2, seed=3)
    assert fd["sweep"]["down_start"] == "up_end"
    h = np.array([r["h"] for r in fd["sweep"]["up"]])
    spread = 0.1 * (pt.h_free - pt.h_jam)
    up, state = P.density_sweep(mod, a, h, n_cars=40, t_run=200.0, seed=3, min_spread=spread)
    down, _ = P.density_sweep(mod, a, h[::-1], n_cars=40, t_run=200.0, seed=4, state=state, min_spread=spread)
    assert _without_timings(fd["sweep"]["down"]) == _without_timings(down)
    assert _without_timings(fd["sweep"]["up"]) == _without_timings(up)


def test_failed_plotting_leaves_the_old_record_untouched(tmp_path, monkeypatch):
    """An exception while the figures are drawn (after the whole computation): the previous record's files are
    byte for byte as they were, and no staging folder or half-written file is left."""
    from runtime.traffic import phase_plots

    _quick_ov(tmp_path, workers=0, checks=False)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(before) == {"phase_diagram.json", "phase_diagram.md", "phase_diagram.png", "fundamental_diagram.png"}

    def broken(data, path):
        path.write_bytes(b"half a figure")
        raise RuntimeError("the plotting failed")

    monkeypatch.setattr(phase_plots, "plot_fundamental", broken)
    with pytest.raises(RuntimeError, match="the plotting failed"):
        _quick_ov(tmp_path, workers=0, checks=False, sweep={**QUICK_OV["sweep"], "seed": 7})
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_output_folder_is_checked_before_computing(tmp_path, capsys):
    """A folder holding other files, another model's phase diagram, or a full one for a --quick run is refused
    (exit 2, one line, nothing written) before anything is computed; --workers must be >= 0, and --workers
    with --scheduler is refused by the parser."""
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    other = tmp_path / "other"
    other.mkdir()
    (other / "phase_diagram.json").write_text(json.dumps({"metadata": {"model": "gov_paper"}, "quick": False}))
    full = tmp_path / "full"
    full.mkdir()
    (full / "phase_diagram.json").write_text(json.dumps({"metadata": {"model": "ov_bando"}, "quick": False}))
    cases = [(foreign, [], "not a phase diagram record"), (other, [], "of 'gov_paper', not of 'ov_bando'"),
             (full, ["--quick"], "full phase diagram"), (tmp_path / "new", ["--workers", "-1"], "workers = -1")]
    for folder, extra, words in cases:
        before = sorted(p.name for p in folder.iterdir()) if folder.exists() else None
        assert main(["phase-diagram", "ov_bando", *extra, "--out", str(folder)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err, err
        assert (sorted(p.name for p in folder.iterdir()) if folder.exists() else None) == before
    assert (foreign / "notes.txt").read_text() == "mine"
    with pytest.raises(SystemExit) as stop:
        main(["phase-diagram", "ov_bando", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1", "--out", str(foreign)])
    assert stop.value.code == 2


def test_a_jam_whose_cars_drive_backwards_is_named_in_the_summary():
    """The shipped FVDM record (docs/phase/fvdm) has a jam at kappa = 0.30 kappa_c with h_jam = 6.766, where Helbing and
    Tilch's V = V1 + V2 tanh(C1 (h - lc) - C2) = -0.15 m/s: the table showed it, nothing said so. The record now holds
    each jam plateau's uniform-flow speed (speed_jam; nan where the law has no positive one), and the summary names the
    jams without a forward flow."""
    from runtime.core.loader import load_generated
    from runtime.traffic.phase_record import summary_markdown
    from runtime.traffic.phase_theory import flow_speed
    from tests.conftest import ROOT

    fvdm = load_generated(ROOT / "generated" / "fvdm.py")
    data = json.loads((ROOT / "docs" / "phase" / "fvdm" / "phase_diagram.json").read_text(encoding="utf-8"))
    p = fvdm.PARAMETERS
    backwards = []
    for row in data["binodal"]:
        row["speed_jam"] = float(flow_speed(fvdm, row["h_jam"], row["a"]))
        ve = p["V1"] + p["V2"] * math.tanh(p["C1"] * (row["h_jam"] - p["lc"]) - p["C2"])  # V_e = V, whatever kappa
        if ve > 0:
            assert row["speed_jam"] == pytest.approx(ve, rel=1e-12)
        else:
            assert math.isnan(row["speed_jam"])
            backwards.append(row)
    assert backwards
    summary = summary_markdown(data)
    assert "the jam plateau has no forward uniform flow (its speed V_e(h_jam) is not positive)" in summary
    assert all(f"(h_jam = {r['h_jam']:.6g})" in summary for r in backwards)
    for row in backwards:
        row["speed_jam"] = 1.0
    assert "no forward uniform flow" not in summary_markdown(data)
