"""The code version a record names (runtime.core.provenance): the commit, marked when the checkout was edited."""

from __future__ import annotations

import pytest

from runtime.core import provenance


@pytest.fixture
def git(monkeypatch):
    answers = {}
    monkeypatch.setattr(provenance, "_git", lambda *args: answers.get(args[0]))
    provenance.git_commit.cache_clear()
    yield answers
    provenance.git_commit.cache_clear()


def test_a_clean_checkout_names_its_commit(git):
    git.update({"rev-parse": "0123456789ab", "status": ""})
    assert provenance.git_commit() == "0123456789ab"


def test_an_edited_checkout_is_marked_dirty(git):
    """A record written from edited files named the commit alone, which is not the code that ran."""
    git.update({"rev-parse": "0123456789ab", "status": " M runtime/core/runs.py"})
    assert provenance.git_commit() == "0123456789ab+dirty"
    assert provenance.code_version(phase="phase 0.2") == {"runtime": provenance.__version__, "phase": "phase 0.2",
                                                          "git": "0123456789ab+dirty"}


def test_outside_a_repository_it_is_unknown(git):
    assert provenance.git_commit() == "unknown"


def test_every_result_records_the_code_version():
    from runtime import load_generated, simulate
    from tests.conftest import ROOT

    res = simulate(load_generated(ROOT / "generated" / "idm.py"), 20, h=25.0, t_max=2.0, seed=1)
    assert res.metadata["code_version"] == provenance.code_version()
