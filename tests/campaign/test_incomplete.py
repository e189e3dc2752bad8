"""An interrupted campaign (fewer runs than planned) is announced at the top of `mc check` and
`mc report`, and its verdict is never a PASS unless --allow-incomplete is given."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from mc.campaign import read_manifest, run_campaign
from mc.campaign.fake import FakeRunner, run_id_of
from mc.cli import main
from mc.errors import EXIT_NOT_PASS, EXIT_OK

SPEC = """base = "nominal"
design = "lhs"
[params]
masses_kg = { dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }
"""
REQS = """[[check]]
name = "completed"
column = "status"
op = "=="
value = 0
reason = "the run must reach t_end"
"""


@dataclass(frozen=True)
class StopAt:
    """Ctrl-C at run ``stop``: the campaign ends interrupted with the chunks before it kept."""

    stop: int

    def __call__(self, case):
        if run_id_of(case) == self.stop:
            raise KeyboardInterrupt
        return FakeRunner()(case)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    d = tmp_path_factory.mktemp("inc")
    spec = d / "spec.toml"
    spec.write_text(SPEC)
    (d / "reqs.toml").write_text(REQS)
    out = d / "camp"
    res = run_campaign(spec, 40, out, seed=3, chunk_size=5, runner=StopAt(25), progress="none")
    assert res.interrupted and res.n_done == 25
    assert read_manifest(out)["status"] == "interrupted"
    return out


def _args(camp):
    return [str(camp), "--max-failure-rate", "0.5", "--requirements", str(camp.parent / "reqs.toml")]


def test_check_says_incomplete_first_and_never_passes(interrupted, capsys):
    rc = main(["check", *_args(interrupted)])
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("INCOMPLETE campaign: 25 of 40 planned runs done (manifest status interrupted)")
    assert rc == EXIT_NOT_PASS and "verdict: INCONCLUSIVE" in out[-1]
    rc = main(["check", *_args(interrupted), "--allow-incomplete"])
    out = capsys.readouterr().out.splitlines()
    assert rc == EXIT_OK and out[0].startswith("INCOMPLETE campaign: 25 of 40") and "verdict: PASS" in out[-1]


def test_check_json_carries_the_completeness(interrupted, capsys):
    import json

    rc = main(["check", *_args(interrupted), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == EXIT_NOT_PASS and d["verdict"] == "INCONCLUSIVE" and d["passed"] is False
    assert d["incomplete"].startswith("INCOMPLETE campaign: 25 of 40")


def test_report_banner_at_the_top(interrupted, tmp_path, capsys):
    out = tmp_path / "rep"
    rc = main(["report", *_args(interrupted), "--out", str(out), "--n-boot", "10"])
    assert rc == 0
    html = (out / "index.html").read_text()
    body = html[html.index("<body>") :]
    assert body.index("INCOMPLETE campaign: 25 of 40 planned runs done") < body.index("<h2")
    assert "verdict INCONCLUSIVE" in html
