"""The one parser of cell values and KEY=VALUE parameters (harness.values)."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from harness import UserError
from harness.values import as_bool, finite_or_none, sampler_params, to_float


def test_to_float_and_finite_or_none():
    assert to_float("0.25") == 0.25 and to_float(3) == 3.0
    assert math.isnan(to_float("")) and math.isnan(to_float(None)) and math.isnan(to_float("abc"))
    assert to_float("x", default=-1.0) == -1.0
    assert finite_or_none("1e-3") == 1e-3
    assert finite_or_none("nan") is None and finite_or_none(float("inf")) is None and finite_or_none(None) is None


def test_sampler_params_reads_every_spelling():
    assert sampler_params({"a": 1}) == {"a": 1}
    for empty in (None, float("nan"), "", "  ", "{}"):
        assert sampler_params(empty) == {}
    assert sampler_params('{"randomization": "owen"}') == {"randomization": "owen"}  # the CSV column
    assert sampler_params("randomization=owen, scale=2") == {"randomization": "owen", "scale": 2}
    assert sampler_params(["randomization=owen", "bits=16", "x="]) == {"randomization": "owen", "bits": 16, "x": ""}
    assert sampler_params("[1, 2]") == {} and sampler_params("{broken") == {}


def test_sampler_params_names_the_option_of_a_bad_item():
    with pytest.raises(UserError, match="invalid parameter 'owen'") as exc:
        sampler_params(["owen"], what="--param")
    assert exc.value.key == "--param" and exc.value.allowed == "KEY=VALUE"


def test_as_bool_after_a_csv_round_trip():
    s = pd.Series([True, "True", "false", "1", 0, float("nan"), None, "yes"])
    assert as_bool(s).tolist() == [True, True, False, True, False, False, False, True]
