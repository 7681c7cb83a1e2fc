"""`python -m runtime simulate MODEL --h 25 --set a=0.73 --init perturbed` for a law (issue 19 item 5).

The IDM is generated/idm.py; the paper's OV model written as a law is a sealed copy of a hand-written fixture
(the command line runs generated modules only). The commands run through main(argv) in the default tier and as
real processes in the second. The result file holds the headway extremes per sample and records the model,
its parameters (the --set value), the seed and the code version; the same call in Python gives the same
arrays bitwise. A collision (the paper's OV model written as a law, well below its critical drag) ends the run
with exit status 2 and one line naming the car and the time, and leaves no file behind.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import runtime
from runtime import bind
from runtime.core.loader import load_generated
from tests.cli.commands import main_in_process
from tests.conftest import ROOT
from tests.support.laws import sealed_gov_law

pytestmark = pytest.mark.slow  # main(argv) in the default tier, real processes in the second

GENERATED_IDM = ROOT / "generated" / "idm.py"


@pytest.fixture(scope="module")
def models():
    return {"idm": GENERATED_IDM, "gov": sealed_gov_law()}


@pytest.fixture
def cli(runslow):
    """``python -m runtime ARGS`` in cwd: through runtime.cli.main(argv) in this process in the default tier, as a
    real process in the second (tests/tiers.py); either way its exit status and its two streams."""

    def run(*args: str, cwd):
        if not runslow:
            return main_in_process(["-m", "runtime", *args], cwd)
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        return subprocess.run([sys.executable, "-m", "runtime", *args], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=600, check=False)

    return run


def test_simulate_a_law_from_the_command_line(cli, models, tmp_path):
    out = tmp_path / "idm.npz"
    r = cli("simulate", str(models["idm"]), "--h", "25", "--set", "a=0.73", "--init", "perturbed", "--N", "100",
            "--t-max", "200", "--seed", "1", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert str(out) in r.stdout and "a = 0.73" in r.stdout and "N = 100" in r.stdout and "h = 25" in r.stdout
    with np.load(out, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "metadata"}
        meta = json.loads(str(data["metadata"]))
    assert arrays["t"].shape == arrays["h_max"].shape == arrays["h_min"].shape == (200,)
    assert np.all(arrays["h_min"] <= 25.0) and np.all(arrays["h_max"] >= 25.0)
    assert meta["family"] == "law" and meta["seed"] == 1 and meta["runtime_version"] == runtime.__version__
    assert meta["model_parameters"]["a"] == 0.73 and meta["parameters"]["h"] == 25.0
    # the same run in Python (the module the command line loaded, bound the same way)
    mod = bind(load_generated(models["idm"]), {"a": 0.73})
    res = runtime.simulate(mod, 100, h=25.0, t_max=200.0, init="perturbed", seed=1)
    assert np.array_equal(res.h_max, arrays["h_max"]) and np.array_equal(res.x, arrays["x"])


def test_a_collision_ends_the_command_with_one_line_and_no_file(cli, models, tmp_path):
    out = tmp_path / "crash.npz"
    r = cli("simulate", str(models["gov"]), "--set", "a=0.6", "--h", "2", "--init", "perturbed", "--N", "50",
            "--t-max", "500", "--seed", "1", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and "law_gov_fixture: collision at t = " in line and ": car " in line
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == []  # nothing half-written


@pytest.mark.parametrize(("model", "init", "choices"), [
    ("idm", "paper", "choose one of perturbed, uniform"),  # it offered "state", which --init does not take
    ("gov_paper", "perturbed", "choose one of paper, paper-exact, uniform, file, continue, travelling"),
])
def test_an_init_of_another_family_is_refused_naming_the_models_own(cli, tmp_path, model, init, choices):
    r = cli("simulate", str(ROOT / "generated" / f"{model}.py"), "--h", "25", "--init", init, "--t-max", "10",
            "--out", str(tmp_path / "x.npz"), cwd=tmp_path)
    assert r.returncode == 2 and "\n" not in r.stderr.strip(), r.stderr
    assert f"--init {init} is not an initial condition of a" in r.stderr and choices in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []
