"""A campaign recorded before some case fields existed (e.g. tether_nodes, issue 27) is still re-flown: its
identity over its own fields is the recorded one when the later fields sit at their defaults (the default of
an added field keeps today's model: tether_nodes = 0 is the paper's massless tether, bit for bit)."""

from __future__ import annotations

import json

import pytest

from tests.helpers.fake_campaign import make_fake_campaign
from mc.campaign.api import spec_from_manifest
from mc.errors import InputError

LATER = ("tether_nodes", "tether_density_kg_m")


def _as_older(path, identity=None):
    mp = path / "manifest.json"
    man = json.loads(mp.read_text())
    _, spec = spec_from_manifest(path)
    for k in LATER:
        man["base_case"].pop(k, None)
    man["identity"]["spec_identity"] = identity or spec.identity(case_fields=set(man["base_case"]))
    mp.write_text(json.dumps(man, indent=1))
    return spec


def test_an_older_campaign_loads_and_a_tampered_one_does_not(tmp_path):
    info = make_fake_campaign(tmp_path / "c", 6, n_t=5, chunk_size=6, histories=False)
    spec = _as_older(info["path"])
    man, again = spec_from_manifest(info["path"])
    assert again.base == spec.base and "tether_nodes" not in man["base_case"]
    _as_older(info["path"], identity="0" * 64)
    with pytest.raises(InputError, match="identity mismatch"):
        spec_from_manifest(info["path"])
