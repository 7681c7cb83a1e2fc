"""Run arguments are honoured as given or refused in one line before any work: a travelling start is a wave, t_max
is not shortened, a record too short or zero runs refused, unwritable outputs and memory checked up front."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from tests.cli.commands import SHORT_RUN, Run, assert_refused, derive, python_script, runtime, tree_digest
from tests.tiers import first_in_default

pytestmark = pytest.mark.slow  # main(argv) in the default tier, real processes in the second (tests/cli/commands.py)


def test_travelling_init_does_not_return_the_uniform_flow(run, proj):
    """Issue 9: "`--init travelling` at eps = 0.9 returns the uniform flow as "the travelling wave" (amplitude
    1e-16)." Either refused in one line, or a real wave (headway spread well above rounding)."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.9", "--init", "travelling", "--t-max", "1",
                    "--out", "r.npz"), proj)
    if r.returncode == 0:
        with np.load(proj / "r.npz", allow_pickle=False) as data:
            spread = float(data["h_max"][0] - data["h_min"][0])
        assert spread > 1e-2, f"the travelling start is the uniform flow (h_max - h_min = {spread:.3g})"
    else:
        assert_refused(r, "runtime", "travelling")


def test_travelling_wave_api_does_not_return_the_uniform_flow(run, proj):
    """Issue 9: "`--init travelling` at eps = 0.9 returns the uniform flow as "the travelling wave" (amplitude
    1e-16)." -- the public ``travelling_wave`` raises or returns a real wave."""
    r = run(python_script("""
        from runtime import load_generated, travelling_wave
        try:
            wave = travelling_wave(load_generated('generated/gov_paper.py'), 0.9, 32)
        except Exception as exc:
            print('raised', type(exc).__name__, exc)
        else:
            print('amplitude', wave.amplitude)
        """), proj)
    assert r.returncode == 0, r.describe()
    word, value = r.stdout.split()[:2]
    assert word == "raised" or float(value) > 1e-2, f"travelling_wave returned the uniform flow: {r.stdout.strip()}"


def test_validate_granular_refuses_zero_runs(run, proj):
    """Issue 9: "`validate granular_paper --runs 0` runs 24 runs"."""
    r = run(runtime("validate", "granular_paper", "--runs", "0", "--out", "v"), proj, timeout=20)
    assert_refused(r, "runtime", "runs")
    assert not tree_digest(proj / "v")


def test_spectrum_refuses_a_record_too_short_to_fit(run, proj):
    """Issue 9: "`spectrum` with a record shorter than 200 prints a header and no exponents, exit 0"."""
    r = run(runtime("spectrum", "granular_paper", "--N", "16", "--runs", "2", "--t-max", "150", "--out", "s.npz"), proj)
    assert_refused(r, "runtime", r"t.max|record|sample")
    assert not (proj / "s.npz").exists()


@pytest.mark.parametrize("command", ["simulate", "spectrum"])
def test_t_max_is_not_silently_shortened(run, proj, command):
    """Issue 9: "`--t-max 10.5` silently becomes 10". Either refused in one line, or the run lasts 10.5."""
    if command == "simulate":
        t_max, args = 10.5, ["simulate", "gov_paper", "--N", "32", "--eps", "0.5"]
    else:
        t_max, args = 256.5, ["spectrum", "granular_paper", "--N", "16", "--runs", "2"]
    r = run(runtime(*args, "--t-max", t_max, "--out", "r.npz"), proj)
    if r.returncode == 0:
        with np.load(proj / "r.npz", allow_pickle=False) as data:
            last = float(data["t"][-1])
        assert last == t_max, f"--t-max {t_max} ran to t = {last}"
    else:
        assert_refused(r, "runtime", r"t.max")


def test_check_with_absolute_paths_from_another_directory(run, proj, tmp_path):
    """Issue 9: "`derive ABS_PATH --out ABS_DIR --check` from another working directory reports false drift (the
    header path is made relative to the cwd)."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = run(derive(proj / "models" / "gov_paper.py", "--out", proj / "generated", "--check"), elsewhere, timeout=120)
    assert r.returncode == 0 and "no drift" in r.stdout, r.describe()


# =============================================================================================
# Hangs and slow interrupts


def test_negative_snapshot_interval_is_refused(run, proj):
    """Issue 9: "`simulate(..., snapshot_interval=-5)` loops forever and eats memory (180 MB/s)."""
    r = run(python_script("""
        from runtime import simulate
        try:
            simulate('generated/gov_paper.py', 32, eps=0.5, t_max=10.0, snapshot_interval=-5)
        except MemoryError:
            raise
        except Exception as exc:
            print('raised', type(exc).__name__, exc)
        else:
            print('returned')
        """), proj, timeout=20, memory_gib=3)
    assert r.returncode == 0 and r.stdout.startswith("raised"), r.describe()
    assert "snapshot" in r.stdout, r.stdout


UNWRITABLE = {
    "simulate-out": ["simulate", "gov_paper", "--N", "20000", "--eps", "0.5", "--t-max", "20000", "--out", "afile/r.npz"],
    "simulate-checkpoint": ["simulate", "gov_paper", "--N", "20000", "--eps", "0.5", "--t-max", "20000",
                            "--checkpoint", "afile/ck.npz", "--out", "r.npz"],
    "spectrum-out": ["spectrum", "granular_paper", "--N", "256", "--runs", "16", "--t-max", "2048", "--out", "afile/s.npz"],
    "validate-out": ["validate", "gov_paper", "--quick", "--out", "afile/v"],
}


def _empty_runtime_cache(tmp_path: Path) -> dict:
    """A private, empty HN_RUNTIME_CACHE: the runtime renders a stepper there before it computes anything."""
    (tmp_path / "runtime-cache").mkdir(exist_ok=True)
    return {"HN_RUNTIME_CACHE": str(tmp_path / "runtime-cache")}


def _assert_nothing_compiled(tmp_path: Path, r: Run) -> None:
    """The refusal came before the work: no stepper was rendered, so nothing was compiled or run."""
    rendered = sorted(p.name for p in (tmp_path / "runtime-cache").iterdir())
    assert not rendered, f"the runtime prepared a run before refusing it ({rendered}):\n{r.describe()}"


# one case of each matrix in the default tier (a real process each), the whole matrix in the second
@pytest.mark.parametrize("case", first_in_default(sorted(UNWRITABLE, key=lambda c: c != "simulate-out")))
def test_unwritable_output_is_found_before_the_run(run, proj, tmp_path, case):
    """Issue 9: "An unwritable `--out` or `--checkpoint` is discovered only after the whole run." -- "one place that
    validates inputs and output writability before any computation" (the target lies under a regular file)."""
    (proj / "afile").write_text("a file, not a folder\n")
    r = run(runtime(*UNWRITABLE[case]), proj, timeout=15, env=_empty_runtime_cache(tmp_path))
    assert_refused(r, "runtime", "afile")
    _assert_nothing_compiled(tmp_path, r)


MEMORY = {
    "simulate-N": ["simulate", "gov_paper", "--N", "1000000000", "--eps", "0.5", "--t-max", "1", "--out", "r.npz"],
    "simulate-t-max": ["simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "1e12", "--out", "r.npz"],
    "spectrum-t-max": ["spectrum", "granular_paper", "--N", "16", "--runs", "2", "--t-max", "1e12", "--workers", "1",
                       "--out", "r.npz"],
}


@pytest.mark.parametrize("case", first_in_default(sorted(MEMORY)))
def test_memory_is_checked_before_anything_is_allocated(run, proj, tmp_path, case):
    """Issue 9: "memory errors for `--N 1000000000` or `--t-max 1e12` (say how much memory is needed)" -- refused up
    front with a line that says how much memory the run needs (the process runs under a 4 GiB address-space
    limit, so an attempt fails instead of swapping)."""
    r = run(runtime(*MEMORY[case]), proj, timeout=20, memory_gib=4, env=_empty_runtime_cache(tmp_path))
    assert_refused(r, "runtime", "memory", r"\d\s*([kMGTP]i?B|bytes)\b")
    _assert_nothing_compiled(tmp_path, r)


def test_init_state_is_not_offered_by_the_cli(run, proj):
    """Issue 9: "`--init state` is offered by the CLI but can never work there"."""
    r = run(runtime("simulate", "--help"), proj)
    assert r.returncode == 0, r.describe()
    choices = re.search(r"--init \{([^}]*)\}", r.stdout)
    assert choices is None or "state" not in choices.group(1).split(","), f"--init offers {choices.group(1)}"
    r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--init", "state", "--out", "r.npz"), proj)
    assert_refused(r, "runtime", "state")

