"""Sweeps (issue 10): the grid, the record, failed points recorded, and the same JSON on every backend."""

from __future__ import annotations

import json

import pytest

from runtime.core.errors import UsageError
from runtime.traffic.sweep import grid_points, parse_grid, run_sweep
from tests.conftest import ROOT, load_generated

FAMILY = ROOT / "generated" / "gov_family.py"


def test_grid_syntax():
    mod = load_generated("gov_family")
    assert parse_grid(mod, ["f0=0.3,0.6"]) == {"f0": [0.3, 0.6]}
    assert parse_grid(mod, ["f0=0.1:0.9:5", "f0=0.3,0.15"]) == {"f0": pytest.approx([0.1, 0.3, 0.5, 0.7, 0.9, 0.15])}
    with pytest.raises(UsageError, match="not a parameter"):
        parse_grid(mod, ["g=1"])
    with pytest.raises(UsageError, match="not a number"):
        parse_grid(mod, ["f0=abc"])
    points = grid_points({"f0": [0.3, 0.6]}, [0.25, 0.125], None)
    assert [(p["parameters"]["f0"], p["eps"], p["N"]) for p in points] == [
        (0.3, 0.25, 64), (0.3, 0.125, 128), (0.6, 0.25, 64), (0.6, 0.125, 128)]


def _without_run_details(record: dict) -> dict:
    meta = {k: v for k, v in record["metadata"].items() if k not in ("backend", "engine", "wall_seconds")}
    return {"points": record["points"], "metadata": meta}


def test_sweep_on_a_cluster_equals_the_sweep_in_process(tmp_path, dask_scheduler):
    """Two parameter values and one against the sign the model declares: that point carries its error, the others
    the constants (from constants(f0=...)) and the lattice travelling wave; a cluster of 2 worker processes writes
    the same JSON as the in-process engine."""
    settings = ["f0=0.3,0.6,-0.1"]
    one = json.loads(run_sweep(FAMILY, settings, eps_values=[0.25], workers=0, out=tmp_path / "a").read_text())
    two = json.loads(run_sweep(FAMILY, settings, eps_values=[0.25], scheduler=dask_scheduler, out=tmp_path / "b")
                     .read_text())
    assert one["metadata"]["backend"] == "in-process" and two["metadata"]["backend"] == dask_scheduler
    assert _without_run_details(one) == _without_run_details(two)
    good, bad = one["points"][:2], one["points"][2]
    assert "f0 = -0.1 must be positive" in bad["error"]  # the sign models/gov_family.py declares for f0
    fam = load_generated("gov_family")
    for p in good:
        c = fam.constants(f0=p["parameters"]["f0"])
        assert p["constants"]["GAMMA_STAR"] == c["GAMMA_STAR"]
        wave = p["travelling_wave"]
        assert abs(wave["amplitude"] / c["AMPLITUDE"] - 1) < 0.1  # eps = 1/4: the lattice is within O(eps^2)
        assert abs(wave["velocity"] / fam.jam_velocity(0.25, c["C0"], c["GAMMA_STAR"]) - 1) < 0.01
    assert (tmp_path / "a" / "sweep.png").exists()
    with pytest.raises(UsageError, match="holds the sweep"):
        run_sweep(ROOT / "generated" / "gov_paper.py", [], eps_values=[0.25], workers=0, out=tmp_path / "a")


def test_sweep_simulates_every_point_to_its_travelling_wave(tmp_path):
    """--simulate: at every parameter value the compiled stepper runs at that value (params argument) and
    reaches the lattice travelling wave of the same point; a run at another f0 would miss it by O(0.1)."""
    record = json.loads(run_sweep(FAMILY, ["f0=0.4,0.6"], eps_values=[0.25], simulate=True, workers=0,
                                  out=tmp_path / "s").read_text())
    amplitudes = []
    for p in record["points"]:
        sim, wave = p["simulation"], p["travelling_wave"]
        assert sim["converged"], p
        assert sim["amplitude"] == pytest.approx(wave["amplitude"], rel=1e-4), p["parameters"]
        amplitudes.append(wave["amplitude"])
    assert abs(amplitudes[0] - amplitudes[1]) > 0.05


@pytest.mark.parametrize("workers, scheduler, why", [(-1, None, "integer >= 0"), (1.5, None, "integer >= 0"),
                                                     (2, "tcp://localhost:8786", "not both")])
def test_sweep_refuses_engine_arguments_before_it_computes(tmp_path, workers, scheduler, why):
    with pytest.raises(UsageError, match=why):
        run_sweep(FAMILY, ["f0=0.4"], eps_values=[0.25], workers=workers, scheduler=scheduler, out=tmp_path / "a")
    assert not (tmp_path / "a").exists()
