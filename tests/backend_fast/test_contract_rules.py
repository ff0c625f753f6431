"""Rules the OpenAPI document states itself rather than as x-cross-field-rules: controller_rate_hz
is 0 or at least MIN_CONTROLLER_RATE_HZ in the schema, the same values ModelOptions accepts."""

from __future__ import annotations

import jsonschema
import pytest

from backend.api.contract import options_schema
from heli_core.options import MIN_CONTROLLER_RATE_HZ, ModelOptions, OptionError


@pytest.mark.parametrize("rate", [0.0, MIN_CONTROLLER_RATE_HZ, 1000.0, 5.0, 0.5, -1.0, 9.99])
def test_the_schema_and_the_options_agree_on_the_controller_rate(rate):
    schema = options_schema()
    try:
        jsonschema.validate({"controller_rate_hz": rate}, schema)
        schema_ok = True
    except jsonschema.ValidationError:
        schema_ok = False
    try:
        ModelOptions(controller_rate_hz=rate)
        options_ok = True
    except OptionError:
        options_ok = False
    assert schema_ok == options_ok == (rate == 0.0 or rate >= MIN_CONTROLLER_RATE_HZ)
