"""run_case's result type: a typed summary with one field per contract column, units documented."""

from __future__ import annotations

import dataclasses
import math

import pytest

from mc.model.simulate import RunSummary, SimResult
from mc.outputs import SUMMARY


def _summary(**over):
    vals = {
        o.name: (0 if o.dtype.startswith("int") else True if o.dtype == "bool" else "" if o.dtype == "string" else 1.5)
        for o in SUMMARY
    }
    vals.update(over)
    return RunSummary(**vals)


def test_fields_are_the_contract_and_documented():
    assert [f.name for f in dataclasses.fields(RunSummary)] == [o.name for o in SUMMARY]
    for o in SUMMARY:
        assert f"    {o.name} ({o.unit}): " in RunSummary.__doc__
    with pytest.raises(TypeError):
        RunSummary(status=0)  # every contract column is required


def test_attribute_and_mapping_access_agree():
    s = _summary(status=3, fail_reason="max_steps", omega_final=math.nan, tension_max_N=2.5)
    assert s.tension_max_N == s["tension_max_N"] == dict(s)["tension_max_N"] == 2.5
    assert list(s) == [o.name for o in SUMMARY] and len(s) == len(SUMMARY)
    assert s.get("no_such_output") is None and "omega_final" in s
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.omega_final = 1.0
    r = SimResult(s, {})
    assert (r.ok, r.status, r.fail_reason) == (False, 3, "max_steps")
    assert SimResult(_summary(), {}).ok
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.summary = s
