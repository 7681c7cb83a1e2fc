"""The quick validation: report, figures and the numbers it asserts for the paper's model."""

from __future__ import annotations

import json

from runtime.cli import main as runtime_main


def test_quick_validation_writes_report_and_figures(tmp_path):
    out = tmp_path / "val"
    assert runtime_main(["validate", "gov_paper", "--quick", "--out", str(out)]) == 0
    report = (out / "report.md").read_text()
    for fig in ("fig1_coexistence.png", "fig2_profiles.png", "spacetime.png"):
        assert (out / fig).stat().st_size > 10_000
        assert fig in report
    # both quick runs reach the travelling wave (steady-state test) and are recorded
    assert report.count(", steady |") == 2
    assert "NOT steady" not in report
    assert "## Relaxation toward the steady state" in report
    meta = json.loads((out / "validation.json").read_text())
    assert meta["model"] == "gov_paper" and meta["quick"] is True
    assert len(list(out.glob("run_eps*.npz"))) == 2
    # the extrapolated lattice amplitude and gamma meet the theory
    line = next(ln for ln in report.splitlines() if ln.startswith("Fit c0 + c2 eps^2"))
    for token in line.split("(")[1:]:
        if token.startswith("theory"):
            rel = float(token.split(",")[1].split(")")[0])
            assert abs(rel) < 1e-4


def test_relaxation_time_grows_with_system_size():
    """Measured at eps = 1/4: rate x N = 0.0964, 0.0943 for N = 64, 128; 1/rate = 664 at N = 64,
    where an independent C code found a relaxation time of about 660. The time-stepped rate is the
    lattice's slowest eigenvalue (measured within 0.3 %), and the derived law relaxation_rate is within
    its O(eps^2) correction of it (measured 1.0 % and 3.5 % at eps = 1/4; docs/slow_dynamics.md)."""
    from runtime.traffic.validate import relaxation_rates
    from tests.conftest import load_generated

    rows = relaxation_rates(load_generated("gov_paper"), 0.25, (64, 128))
    assert all(r.points > 100 for r in rows)
    products = [r.rate * r.n_cars for r in rows]
    assert abs(products[0] / products[1] - 1) < 0.1
    assert 500 < 1 / rows[0].rate < 900
    assert all(abs(r.rate / r.eigenvalue - 1) < 0.01 for r in rows)
    assert all(abs(r.eigenvalue / r.theory - 1) < 0.06 for r in rows)
    assert abs(rows[0].eigenvalue / rows[0].theory - 1) < abs(rows[1].eigenvalue / rows[1].theory - 1)
