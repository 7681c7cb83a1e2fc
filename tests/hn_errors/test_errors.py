"""One error hierarchy and one table of exit codes for both command lines (hn_errors)."""

from __future__ import annotations

import pickle

import pytest

import derive.errors
import hn_errors
import runtime.core.errors
from derive.cli import main as derive_main
from runtime.cli import main as runtime_main


def test_both_packages_raise_the_shared_classes():
    assert derive.errors.UsageError is runtime.core.errors.UsageError is hn_errors.UsageError
    assert issubclass(derive.errors.ModelError, hn_errors.UsageError)
    assert issubclass(derive.errors.VerificationError, hn_errors.CheckFailed)
    assert runtime.core.errors.CheckFailed is hn_errors.CheckFailed
    assert issubclass(hn_errors.UsageError, ValueError) and issubclass(hn_errors.CheckFailed, RuntimeError)
    assert not issubclass(hn_errors.Interrupted, Exception)


@pytest.mark.parametrize("exc, status", [
    (hn_errors.UsageError("x"), 2),
    (derive.errors.ModelError("m.py", "V", "bad"), 2),
    (hn_errors.CheckFailed("x"), 3),
    (derive.errors.VerificationError("x"), 3),
    (hn_errors.Interrupted("SIGTERM"), 130),
    (KeyboardInterrupt(), 130),
    (ZeroDivisionError(), 70),
])
def test_exit_status_table(exc, status):
    assert hn_errors.exit_status(exc) == status


def test_errors_survive_a_worker_process():
    model = pickle.loads(pickle.dumps(derive.errors.ModelError("m.py", "V", "bad")))
    assert (str(model), model.exit_status) == ("m.py: V: bad", 2)
    stop = pickle.loads(pickle.dumps(hn_errors.Interrupted("SIGTERM", "checkpoint kept")))
    assert (stop.signal_name, stop.detail) == ("SIGTERM", "checkpoint kept")


def test_both_command_lines_give_exit_2_for_unusable_input(tmp_path, capsys):
    missing = str(tmp_path / "no_such_model.py")
    assert derive_main([missing, "--out", str(tmp_path)]) == hn_errors.EXIT_USAGE
    assert runtime_main(["resume", str(tmp_path / "no_such.npz"), "--out", str(tmp_path / "r.npz")]) == hn_errors.EXIT_USAGE
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("derive: error: ") and err[-1].startswith("runtime: error: ")
