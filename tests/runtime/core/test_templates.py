"""The one template language (Jinja2) of derive and of the runtime: a missing field is an error, never
empty text, and the numbers a rendered stepper holds come from their one Python definition."""

from __future__ import annotations

import jinja2
import pytest

from derive.codegen import templates as derive_templates
from runtime.core import compile as compile_mod
from runtime.core import rk4
from runtime.core import templates as runtime_templates
from runtime.families import family_of
from tests.conftest import GRANULAR_MODELS, MODELS, load_generated


def test_derive_template_with_a_missing_field_is_refused():
    with pytest.raises(jinja2.UndefinedError, match="'p' is undefined"):
        derive_templates.render("traffic/kernels.py.in")


def test_runtime_template_with_a_missing_field_is_refused():
    with pytest.raises(jinja2.UndefinedError, match="is undefined"):
        runtime_templates.render(rk4.SKELETON, family="", family_name="traffic", family_template="x")


def test_parameter_suffix_is_the_trailing_arguments():
    assert derive_templates.parameter_suffix([]) == ""
    assert derive_templates.parameter_suffix(["p_f0", "p_s"]) == ", p_f0, p_s"


@pytest.mark.parametrize("name", (MODELS[0], GRANULAR_MODELS[0]))
def test_rendered_stepper_takes_rows_and_status_codes_from_python(name):
    mod = load_generated(name)
    stepper = family_of(mod).stepper
    compiled = stepper.stepper_for(mod).compiled
    assert compiled.CORE_ROWS == rk4.CORE_ROWS
    assert compiled.FAMILY_ROWS == stepper.Stepper.FAMILY_ROWS
    assert compiled.WORK_ROWS == stepper.WORK_ROWS == stepper.new_workspace(8).shape[0]
    assert (compiled.STATUS_OK, compiled.STATUS_NONFINITE, compiled.STATUS_COLLISION) == (
        compile_mod.STATUS_OK, compile_mod.STATUS_NONFINITE, compile_mod.STATUS_COLLISION)
    # equal, not identical: another test may have loaded the same generated file as a second module object
    assert compiled.FAST == mod.FAST
