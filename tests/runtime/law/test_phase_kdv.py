"""The phase diagram of a law whose critical point reduces to KdV (the IDM): runtime.law.jam_diagram.

There is no kink pair to converge in N (the binodal refuses, tests/runtime/law/test_phase_generated.py), so the
record holds the exact one-jam waves of the sweeps' ring, the spinodal and the fundamental diagram with its
density sweeps. The checks are independent of the record's code: the ring's Hopf point against the ring
dispersion relation, every wave against its own residual and the mean headway, the IDM's equilibrium floor
against its closed form (V_e exists for s = h - l >= s0 only), the sweeps' jams against the spinodal. The tests of
the written record run in the second tier (one phase diagram, about 6 s); its refusals and parts in the default.
"""

from __future__ import annotations

import json
import math

import pytest

from runtime import bind
from runtime.core.loader import load_generated
from runtime.law.jams import jam_branch, ring_mode
from runtime.traffic import phase as P
from runtime.traffic.phase_theory import equilibrium_floor
from tests.conftest import ROOT

IDM = load_generated(ROOT / "generated" / "idm.py")
N_CARS = 40
A_OVER_AC = (0.999, 0.9, 0.8)  # the first above the 40-car ring's Hopf point (0.9458 a_c)


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    out = tmp_path_factory.mktemp("idm_phase")
    a_c = IDM.CONTROL_C
    path = P.phase_diagram(IDM, [x * a_c for x in A_OVER_AC], out=out, a_fundamental=0.8 * a_c,
                           sweep={"n_cars": N_CARS, "t_run": 300.0, "seed": 3}, workers=0)
    return path, json.loads(path.read_text(encoding="utf-8"))


@pytest.mark.full
def test_a_kdv_laws_phase_diagram_has_no_binodal_and_says_why(record):
    path, data = record
    assert data["binodal"] == [] and "KdV" in data["binodal_reason"]
    assert data["metadata"]["constants"]["reduction"] == "KdV" and data["metadata"]["model"] == "idm"
    assert data["metadata"]["seeds"] == {"sweep_up": 3, "sweep_down": 4}
    names = {p.name for p in path.parent.iterdir()}
    assert {"phase_diagram.json", "phase_diagram.md", "phase_diagram.png", "fundamental_diagram.png"} <= names
    summary = (path.parent / "phase_diagram.md").read_text(encoding="utf-8")
    assert "No binodal" in summary and f"One-jam waves on N = {N_CARS} cars" in summary


@pytest.mark.full
def test_the_rings_jams_start_at_its_hopf_point_and_are_exact(record):
    _, data = record
    jams = data["ring_jams"]
    assert jams["n_cars"] == N_CARS and jams["h"] == pytest.approx(IDM.H_C, rel=1e-15)
    # the Hopf point: ring mode 1 neutral there (the dispersion relation, solved here as a quadratic)
    assert abs(ring_mode(IDM, N_CARS, IDM.H_C, jams["hopf"]).real) < 1e-10
    assert jams["hopf"] < IDM.CONTROL_C  # the longest ring mode is stabler than the infinite lattice's
    rows = jams["rows"]
    assert jams["above_hopf"] == pytest.approx([A_OVER_AC[0] * IDM.CONTROL_C], rel=1e-15)
    assert [r["a"] for r in rows] == pytest.approx([x * IDM.CONTROL_C for x in A_OVER_AC[1:]], rel=1e-15)
    for r in rows:
        assert r["residual"] < 1e-10 and r["h_min"] < IDM.H_C < r["h_max"] and r["v"] > 0
    assert rows[1]["amplitude"] > rows[0]["amplitude"]  # deeper below the Hopf point, a larger jam


@pytest.mark.full
def test_the_fundamental_diagram_sweeps_only_where_the_uniform_flow_exists(record):
    """The IDM's V_e exists for h >= l + s0 = 7 m (s*(0) = s0), not down to H_MIN = l = 5 m, where F is singular:
    the sweeps stay above it (they ran into 'no equilibrium speed at h = 6.44' before)."""
    _, data = record
    fd = data["fundamental"]
    floor = IDM.PARAMETERS["l"] + IDM.PARAMETERS["s0"]
    assert all(math.isfinite(u["q"]) and u["h"] > floor for u in fd["uniform"])
    assert all(r["h"] > floor for r in fd["sweep"]["up"] + fd["sweep"]["down"])
    lo, hi = fd["spinodal"]["h_lo"], fd["spinodal"]["h_hi"]
    assert lo < IDM.H_C < hi
    jammed_up = [r["h"] for r in fd["sweep"]["up"] if r["jams"] > 0]
    # coming from the free side, the uniform flow (perturbed by 1e-4) first jams where it is linearly unstable;
    # the jams then persist to denser flows below h_lo (measured: down to the sweep's densest point)
    assert jammed_up and lo < max(jammed_up) < hi


def test_the_equilibrium_floor_of_the_idm_is_l_plus_s0():
    assert equilibrium_floor(IDM, 1.0, IDM.H_C) == pytest.approx(IDM.PARAMETERS["l"] + IDM.PARAMETERS["s0"], abs=1e-9)


def test_jam_branch_takes_a_bound_module():
    """A law bound at another control value (it appended the bound parameters twice: 'expected 7, got 13')."""
    bound = bind(IDM, {"a": 1.0})
    (plain,), (other,) = (jam_branch(m, 40, 25.0, [1.0]).records for m in (IDM, bound))
    assert other.h_max == pytest.approx(plain.h_max, abs=1e-10) and other.v == pytest.approx(plain.v, abs=1e-12)


@pytest.mark.full
def test_the_command_line_reports_the_kdv_record(tmp_path, capsys):
    from runtime.cli import main

    a_c = IDM.CONTROL_C
    status = main(["phase-diagram", "idm", "--out", str(tmp_path / "pd"), "--a", f"{0.9 * a_c}", "--a-fundamental",
                   f"{0.9 * a_c}", "--sweep-n", "40", "--sweep-t", "100", "--workers", "0"])
    out = capsys.readouterr().out
    assert status == 0 and "no binodal (reduction KdV); 1 one-jam waves on 40 cars" in out, out


def test_an_a_fundamental_above_the_rings_hopf_point_is_refused(tmp_path):
    from runtime.core.errors import UsageError

    with pytest.raises(UsageError, match=r"idm: phase-diagram: no jam at a = .* on the sweeps' ring of 40 cars.*"
                                         r"choose --a-fundamental past it, on its unstable side"):
        P.phase_diagram(IDM, [0.9 * IDM.CONTROL_C], out=tmp_path / "pd", a_fundamental=0.9999 * IDM.CONTROL_C,
                        sweep={"n_cars": 40, "t_run": 100.0, "seed": 0}, workers=0)
    assert not (tmp_path / "pd" / "phase_diagram.json").exists()


def test_a_tasks_refusal_reaches_the_command_line_as_its_own_error(tmp_path, capsys, monkeypatch):
    """An engine task that refuses (a UsageError inside a TaskError) exits 2 with the refusal's label, not as an
    internal error (the sweeps' 'no equilibrium speed at h = 6.44' said 'internal error: TaskError')."""
    import runtime.traffic.fundamental as F
    from runtime.cli import main
    from runtime.core.errors import UsageError

    def refusing(*args, **kwargs):
        raise UsageError("idm: no equilibrium speed at h = 6.44 (V_e = nan); choose another mean headway")

    monkeypatch.setattr(F, "sweep_task", refusing)
    a = f"{0.9 * IDM.CONTROL_C}"
    status = main(["phase-diagram", "idm", "--out", str(tmp_path / "pd"), "--a", a, "--a-fundamental", a,
                   "--sweep-n", "40", "--sweep-t", "100", "--workers", "0"])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("runtime: error: idm density sweeps: task 0: UsageError: idm: no equilibrium")
    assert "internal" not in err and err.count("\n") == 1
    assert not (tmp_path / "pd" / "phase_diagram.json").exists()


@pytest.mark.full
def test_the_record_carries_the_jam_to_longer_rings_and_finds_it_solitary(record):
    """(h_max - h) N, the jam's excess cars, grows far less than the x 2 of a kink pair whose plateaus lengthen
    (tests/runtime/law/test_longer_rings.py holds both behaviours against independent references)."""
    _, data = record
    lad = data["ring_ladder"]
    assert [r["N"] for r in lad["rows"]] == [N_CARS * k for k in (1, 2, 4, 8)] and lad["stopped_by"].startswith("reached")
    assert lad["h"] == pytest.approx(IDM.H_C, rel=1e-15) and lad["a"] == pytest.approx(0.8 * IDM.CONTROL_C, rel=1e-15)
    assert all(r["residual"] < 1e-10 for r in lad["rows"])
    assert 1.0 < lad["excess_ratio"] < 1.3
    assert "a solitary jam" in (record[0].parent / "phase_diagram.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("a_values, a_fundamental", [([-1.0], None), ([1.0, math.nan], None), (None, 0.0), ([True], None)])
def test_control_values_that_are_not_positive_are_refused_before_anything_runs(tmp_path, a_values, a_fundamental):
    """'--a -1' said 'ring mode 1 ... is stable at a = -1 (growth rate nan): no jam below it to follow'."""
    import numpy as np

    from runtime.core.errors import UsageError

    with pytest.raises(UsageError, match=r"idm: phase-diagram needs positive finite values of a \(--a, --a-fundamental\), got "):
        P.phase_diagram(IDM, a_values, out=tmp_path / "pd", a_fundamental=a_fundamental, workers=0)
    assert not (tmp_path / "pd").exists()
    sweep = {"n_cars": 40, "t_run": 100.0, "seed": 0}
    P._check_inputs(IDM, 0, None, sweep, [np.int64(1), np.float64(0.9)], None)  # numpy numbers are numbers


@pytest.mark.parametrize("sweep, tol, message", [
    ({"n_cars": 2}, 1e-6, r"the sweeps' ring size \(--sweep-n\) = 2: need an integer >= 3"),  # after 98 s of binodal
    ({"t_run": 0.0}, 1e-6, r"the sweeps' run length \(--sweep-t\) must be a positive finite number"),
    ({}, 0.0, r"the convergence tolerance \(--tol\) must be a positive finite number"),  # ran as if it were met
    ({}, -1.0, r"the convergence tolerance \(--tol\) must be a positive finite number"),
])
def test_sweep_sizes_and_tolerance_are_refused_before_anything_runs(tmp_path, sweep, tol, message):
    from runtime.core.errors import UsageError

    with pytest.raises(UsageError, match=f"^idm: {message}"):
        P.phase_diagram(IDM, None, out=tmp_path / "pd", sweep=sweep, tol=tol, workers=0)
    assert not (tmp_path / "pd").exists()
