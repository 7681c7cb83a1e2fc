"""The stability map of a law (issue 19 item 6): intervals against Wilson & Ward's criterion in mpmath,
the saddle point against the saddle polynomial, the record, the engine, and every refusal."""

from __future__ import annotations

import itertools
import json
import math
import types

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.law.variables import dv, h, h_back, v
from runtime.cli import main
from runtime.core.errors import UsageError
from runtime.core.loader import load_generated
from runtime.law import dispersion
from runtime.law.stability_map import headway_range, parse_ranges, stability_map
from tests.support.reduction_laws import IDM, IDM_PARAMS

GRID = ["a=0.5:1.5:3", "T=1.0:1.6:2"]


@pytest.fixture(scope="module")
def idm_map(law_files, tmp_path_factory):
    out = tmp_path_factory.mktemp("map")
    path = stability_map(str(law_files["idm"]), GRID, out=out / "m", n_headways=41, workers=0)
    return json.loads(path.read_text(encoding="utf-8")), path


def _ww_reference(values: dict, lo: float, hi: float) -> list[tuple[float, float]]:
    """The string-unstable headway intervals of the IDM from its sympy law, in mpmath (30 digits): V_e by
    findroot, the slopes by sympy diff, Wilson & Ward's F_h > F_v^2/2 - F_dv F_v, its roots by findroot."""
    subs = {s: sp.Float(values[str(s)], 30) for s in IDM_PARAMS}
    F = IDM.subs(subs)
    slopes = [sp.lambdify((h, dv, v, h_back), sp.diff(F, x), "mpmath") for x in (h, dv, v)]
    acc = sp.lambdify((h, dv, v, h_back), F, "mpmath")
    v0 = values["v0"]
    with mpmath.workdps(30):
        def speed(x):
            return mpmath.findroot(lambda u: acc(x, 0, u, x), (mpmath.mpf("1e-9"), mpmath.mpf(v0) * (1 - mpmath.mpf("1e-12"))),
                                   solver="anderson")

        def margin(x):
            u = speed(x)
            f_h, f_dv, f_v = (s(x, 0, u, x) for s in slopes)
            return f_h - f_v**2 / 2 + f_dv * f_v

        floor = values["l"] + values["s0"]  # below s0 + l the IDM's equilibrium speed is 0
        xs = np.linspace(max(lo, floor + 1e-6), hi, 300)
        ms = [margin(mpmath.mpf(x)) for x in xs]
        roots = [float(mpmath.findroot(margin, (mpmath.mpf(xs[i]), mpmath.mpf(xs[i + 1])), solver="anderson"))
                 for i in range(len(xs) - 1) if ms[i] * ms[i + 1] < 0]
        signs = [ms[0] > 0] + [None] * len(roots)
    # the intervals: from the roots, starting unstable if the margin at the low end is positive
    edges = ([float(xs[0])] if signs[0] else []) + roots + ([float(xs[-1])] if (len(roots) + signs[0]) % 2 else [])
    return list(zip(edges[::2], edges[1::2], strict=True))


def test_intervals_match_wilson_ward_in_mpmath(idm_map, idm):
    data, _ = idm_map
    lo, hi = data["headways"]["low"], data["headways"]["high"]
    compared = 0
    for point in data["points"]:
        reference = _ww_reference(point["parameters"], lo, hi)
        got = point["string_unstable_h"]
        assert len(got) == len(reference), (point["parameters"], got, reference)
        for (g_lo, g_hi), (r_lo, r_hi) in zip(got, reference, strict=True):
            floor = point["parameters"]["s0"] + point["parameters"]["l"]
            # unstable from the smallest headway with an equilibrium speed (the IDM's V_e > 0 iff h > s0 + l)
            assert g_lo == (pytest.approx(floor, abs=1e-9) if r_lo < floor + 1e-3 else pytest.approx(r_lo, rel=1e-9))
            compared += 1
            assert g_hi == pytest.approx(r_hi, rel=1e-9)
            compared += 1
        assert point["criterion_disagreements"] == []
    assert compared >= 8


def test_densities_are_the_inverse_headways(idm_map):
    data, _ = idm_map
    for point in data["points"]:
        hs = point["string_unstable_h"]
        assert point["string_unstable_density"] == [[1 / b, 1 / a] for a, b in hs][::-1]
        assert point["unstable_width_h"] == pytest.approx(sum(b - a for a, b in hs))


def test_split_covers_the_unstable_band(idm_map):
    """The convective / absolute classes tile the string-unstable headways (the IDM has no short-wave band)."""
    data, _ = idm_map
    for point in data["points"]:
        parts = sorted(iv for key in ("convective_upstream_h", "absolute_h", "convective_downstream_h") for iv in point[key])
        total = sum(b - a for a, b in parts)
        assert total == pytest.approx(point["unstable_width_h"], rel=1e-9, abs=1e-9)
        for (_, end), (start, _) in itertools.pairwise(parts):
            assert start == pytest.approx(end, abs=1e-9)


def test_record_and_figure(idm_map, idm):
    data, path = idm_map
    assert data["model"] == idm.MODEL["name"]
    assert data["grid"] == {"a": [0.5, 1.0, 1.5], "T": [1.0, 1.6]}
    assert len(data["points"]) == 6
    assert [p["parameters"]["a"] for p in data["points"]] == [0.5, 0.5, 1.0, 1.0, 1.5, 1.5]
    meta = data["metadata"]
    assert meta["seed"] is None and meta["seed_free"] is True
    assert meta["code_version"]["runtime"] and meta["code_version"]["git"]
    assert meta["fixed_parameters"] == {"b": 1.67, "v0": 33.3, "s0": 2.0, "l": 5.0}
    assert (path.parent / "stability_map.png").stat().st_size > 10_000
    assert sorted(meta["files"]) == ["stability_map.json", "stability_map.png"]
    assert not [p for p in path.parent.iterdir() if p.name.startswith(".partial")]


def _saddle_values(slopes, c):
    """sigma(c) at every root of the saddle polynomial of a law without h_back: with z(lambda) = N/D,
    N = lambda^2 + (F_dv - F_v) lambda + F_h, D = F_h + F_dv lambda, the exponent lambda + c log z is
    stationary where N D + c (N' D - N D') = 0; its real part is Re lambda + c ln|z| (independent of the
    min-max search and of Newton in theta)."""
    f_h, f_dv, f_v, f_hb = slopes
    assert f_hb == 0
    N = np.poly1d([1.0, f_dv - f_v, f_h])
    D = np.poly1d([f_dv, f_h])
    poly = N * D + c * (N.deriv() * D - N * D.deriv())
    return [r.real + c * math.log(abs(N(r) / D(r))) for r in poly.roots]


@pytest.mark.parametrize("hh", [12.0, 20.0, 30.0, 45.0])
def test_ray_growth_is_a_saddle_of_the_dispersion_relation(idm, hh):
    p = tuple(idm.PARAMETERS.values())
    slopes = idm.linear_coefficients(hh, *p)
    c_road = -idm.equilibrium_speed(hh, *p) / hh
    for c in (c_road, 0.5 * c_road, -0.2, -0.45):
        sigma = dispersion.ray_growth(slopes, c)
        assert min(abs(sigma - s) for s in _saddle_values(slopes, c)) < 1e-9, (hh, c, sigma)
    # along the most unstable mode's group velocity the growth is the largest temporal growth rate
    _, top, c_g = dispersion.most_unstable(slopes, n_theta=4096)
    assert dispersion.ray_growth(slopes, c_g) == pytest.approx(top, rel=1e-4)


def test_dispersion_agrees_with_the_generated_growth_rate(idm, paper_law):
    for mod, hs in ((idm, (10.0, 24.0, 60.0)), (paper_law, (1.2, 1.65, 2.5))):
        p = tuple(mod.PARAMETERS.values())
        for hh in hs:
            slopes = mod.linear_coefficients(hh, *p)
            for theta in (0.05, 0.7, 2.0, 3.1):
                assert dispersion.max_growth(slopes, theta) == pytest.approx(mod.growth_rate(theta, hh, *p), abs=1e-14)


def test_long_wave_rate_with_h_back(paper_law):
    """-lambda_2 against Re lambda(theta)/theta^2 at small theta, for a law with h_back (the paper's)."""
    p = (1.2,)
    for hh in (1.3, 1.65, 2.2):
        slopes = paper_law.linear_coefficients(hh, *p)
        assert slopes[3] != 0
        theta = 1e-3
        numeric = dispersion.max_growth(slopes, theta) / theta**2
        assert dispersion.long_wave_rate(slopes) == pytest.approx(numeric, rel=1e-4, abs=1e-9)


@pytest.mark.full
def test_engine_gives_the_same_record(law_files, tmp_path, idm_map):
    data, _ = idm_map
    path = stability_map(str(law_files["idm"]), GRID, out=tmp_path / "dask", n_headways=41, workers=2)
    other = json.loads(path.read_text(encoding="utf-8"))
    assert other["metadata"]["engine"]["backend"] == "local"
    assert other["points"] == data["points"]


def test_command_line(law_files, tmp_path, capsys):
    out = tmp_path / "cli"
    assert main(["stability-map", str(law_files["idm"]), "--set", "a=0.6:0.6:1", "--set", "T=1.2:1.6:2",
                 "--n-headways", "24", "--workers", "0", "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert "2 points over a, T" in line
    data = json.loads((out / "stability_map.json").read_text(encoding="utf-8"))
    assert all(p["string_unstable_h"] for p in data["points"])


# --- refusals ---------------------------------------------------------------------------------------

BAD_SETS = [
    ([], "give one or two parameter ranges"),
    (["a"], "expected NAME=LOW:HIGH:COUNT"),
    (["a=0.5,1"], "expected NAME=LOW:HIGH:COUNT"),
    (["zz=0.5:1:3"], "'zz' is not a parameter of the model"),
    (["a=0.5:1:3", "a=1:2:3"], "a is given twice"),
    (["a=x:1:3"], "LOW and HIGH must be numbers"),
    (["a=0.5:inf:3"], "LOW and HIGH must be finite"),
    (["a=0.5:1:2.5"], "COUNT must be an integer"),
    (["a=0.5:1:0"], "COUNT must be at least 1"),
    (["a=1:0.5:3"], "LOW must be below HIGH"),
    (["a=0.5:1:1"], "COUNT 1 needs LOW == HIGH"),
    (["a=0.5:1:2", "T=1:2:2", "b=1:2:2"], "a map spans one or two parameters"),
    (["a=-1:2:4"], r"a = -1 must be positive \(the model declares"),
    (["T=0:2:3"], r"T = 0 must be positive"),
]


@pytest.mark.parametrize(("settings", "message"), BAD_SETS)
def test_bad_ranges_are_refused(idm, settings, message):
    with pytest.raises(UsageError, match=message) as err:
        parse_ranges(idm, settings)
    assert "\n" not in str(err.value) and str(err.value).startswith(f"{idm.MODEL['name']}: stability-map --set")


def test_bad_range_at_the_command_line_writes_nothing(law_files, tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["stability-map", str(law_files["idm"]), "--set", "zz=0.5:1:3", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'zz' is not a parameter" in err
    assert not out.exists()


def test_bad_headway_ranges_are_refused(idm):
    with pytest.raises(UsageError, match="needs LOW < HIGH"):
        headway_range(idm, (30.0, 10.0))
    with pytest.raises(UsageError, match="above the law's minimum headway 5"):
        headway_range(idm, (4.0, 10.0))
    # without a range of its own, from 5 % to 6 times H_C - H_MIN above the minimum
    floor, span = idm.H_MIN, idm.H_C - idm.H_MIN
    assert headway_range(idm) == pytest.approx((floor + 0.05 * span, floor + 6.0 * span), rel=1e-15)
    assert headway_range(types.SimpleNamespace(MODEL={"name": "x", "h_range": (6.0, 150.0)}, H_MIN=5.0)) == (6.0, 150.0)


def test_other_refusals(idm, law_files, tmp_path):
    with pytest.raises(UsageError, match=r"gov_paper is a traffic model, not a law model: stability-map"):
        stability_map(load_generated("generated/gov_paper.py"), ["a=1:2:2"], out=tmp_path / "x")
    # the law family's contract (runtime.families.CONTRACT + LAW_ANALYSIS): a module without its linear theory
    lacking = types.ModuleType("lacking")
    lacking.__dict__.update({k: v for k, v in vars(idm).items() if k not in ("growth_rate", "string_unstable")})
    with pytest.raises(UsageError, match="stability-map needs string_unstable, growth_rate, which the generated law"):
        stability_map(lacking, ["a=1:2:2"], out=tmp_path / "x")
    with pytest.raises(UsageError, match="n_headways must be an integer >= 8"):
        stability_map(idm, ["a=1:2:2"], out=tmp_path / "x", n_headways=3)
    with pytest.raises(UsageError, match="workers = -1"):
        stability_map(idm, ["a=1:2:2"], out=tmp_path / "x", workers=-1)
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(UsageError, match="not a stability map record"):
        stability_map(idm, ["a=1:2:2"], out=other, n_headways=8, workers=0)
    assert not (tmp_path / "x").exists() and sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def test_a_stable_point_has_no_unstable_interval_of_zero_width(idm):
    """The IDM at a = 2, T = 1: stable at every headway (largest growth rate < 0), and S = 0 at the equilibrium
    domain's end h = s0 + l = 7 gave the interval [7, 7] from one grid point's rounding-size rate."""
    from runtime.law.stability_map import point_map

    lo, hi = headway_range(idm)
    values = tuple(2.0 if k == "a" else 1.0 if k == "T" else x for k, x in idm.PARAMETERS.items())
    got = point_map(str(idm.__file__), {}, list(np.linspace(lo, hi, 41)), values)
    assert got["max_growth"] < 0 and got["string_unstable_h"] == [] and got["unstable_width_h"] == 0.0


def test_a_point_whose_minimum_headway_lies_above_the_scan_has_no_flow(law_files, idm, tmp_path, capsys):
    """The IDM's car length l moves its minimum headway (H_MIN = l) above the scan, which is the default model's:
    at l = 252.5 and 500 no scanned headway has a uniform flow (the generated V_e gave 33.19 at h = 25 < l, a root
    with a negative gap, and the record a string-unstable band [5.94, 118.3] of a flow that cannot exist)."""
    from runtime.core.bound import bind

    assert math.isnan(bind(idm, {"l": 500.0}).equilibrium_speed(25.0))
    # the IDM's V_e depends on the gap h - l alone
    assert bind(idm, {"l": 500.0}).equilibrium_speed(525.0) == pytest.approx(bind(idm, {}).equilibrium_speed(30.0),
                                                                              rel=1e-12)
    out = tmp_path / "l"
    assert main(["stability-map", str(law_files["idm"]), "--set", "l=5:500:3", "--n-headways", "41", "--workers", "0",
                 "--out", str(out)]) == 0
    assert "at 2 no headway of the scan" in capsys.readouterr().out
    data = json.loads((out / "stability_map.json").read_text(encoding="utf-8"))
    scan = np.linspace(data["headways"]["low"], data["headways"]["high"], 41)
    default, *beyond = data["points"]
    for p in beyond:
        assert p["equilibrium_h"] == [] and p["string_unstable_h"] == [] and math.isnan(p["max_growth"])
        assert p["no_equilibrium_h"] == pytest.approx(list(scan), rel=1e-15)
    # at l = 5 the flow begins at s0 + l = 7 (V_e = 0 below): the scan's first headway, 5.94, has none
    assert default["equilibrium_h"][0] == pytest.approx(7.0, rel=1e-9) and default["string_unstable_h"]
    assert default["no_equilibrium_h"] == pytest.approx([scan[0]], rel=1e-15)
    assert (out / "stability_map.png").stat().st_size > 0
