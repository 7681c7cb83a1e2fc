"""The runtime's family registry (runtime.families): each family declares the commands that take its
models and its validation's own options; an entry point given a model of another family, or an option
that family has not, refuses it in one line (exit 2) before anything is computed, naming what would work."""

from __future__ import annotations

import pytest

from runtime import validate
from runtime.cli import main
from runtime.core.errors import UsageError
from runtime.families import REGISTRY, entry_of, missing_names, require, validate_options
from tests.conftest import ROOT, load_generated

TRAFFIC = load_generated("gov_paper")
GRANULAR = load_generated("granular_paper")
T, G = str(ROOT / "generated" / "gov_paper.py"), str(ROOT / "generated" / "granular_paper.py")


@pytest.mark.parametrize(("argv", "expected"), [
    (["spectrum", T, "--out", "s.npz"], "not a granular model"),
    (["sweep", G, "--out", "sweep"], "not a traffic model"),
    (["phase-diagram", G, "--out", "phase"], "not a traffic or law model"),  # both families have phase diagrams
    (["validate", T, "--runs", "3", "--out", "v"], "takes no --runs"),
    (["validate", T, "--workers", "2", "--out", "v"], "takes no --workers"),
    # a law has no validator (its lattice analysis is stability-map and phase-diagram): it said AttributeError
    (["validate", str(ROOT / "generated" / "idm.py"), "--quick", "--out", "v"], "not a traffic or granular model"),
])
def test_a_command_refuses_a_model_or_option_of_another_family(argv, expected, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and "\n" not in err
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


def test_a_refusal_names_the_commands_that_run_the_model():
    with pytest.raises(UsageError) as err:
        require(TRAFFIC, "spectrum")
    assert all(f"python -m runtime {c} gov_paper" in str(err.value) for c in entry_of(TRAFFIC).commands)
    assert require(GRANULAR, "spectrum") is REGISTRY["granular"]


def test_validation_options_belong_to_their_family():
    assert validate_options(GRANULAR, {"runs": 3, "workers": None, "scheduler": None}) == {"runs": 3}
    assert validate_options(TRAFFIC, {"runs": None}) == {}
    with pytest.raises(UsageError, match="takes no --scheduler"):
        validate(TRAFFIC, scheduler="tcp://nowhere:8786")
    with pytest.raises(UsageError, match="takes no --seed"):  # an option no family has
        validate_options(GRANULAR, {"seed": 1})


def test_a_flag_of_the_module_adds_the_names_it_promises():
    entry = entry_of(GRANULAR)
    assert set(entry.flagged["SHARED_TANH"]) <= set(entry.required_names(GRANULAR)) or not GRANULAR.SHARED_TANH
    assert missing_names(GRANULAR) == [] and missing_names(TRAFFIC) == []

