"""The CI gate (pipelines/ci.toml) must fail on a regressed design and never pass a broken pipeline."""

from pathlib import Path

from mc.cli.pipeline import run_pipeline

ROOT = Path(__file__).resolve().parents[2]


def _overrides(tmp_path, spec, n):
    return {
        # base "": the spec's own base case, not the gate's shipped design (the broken spec names its own)
        "run": {"n": n, "spec": str(spec), "base": "", "out": str(tmp_path / "ci"), "jobs": 1},
        "check": {"campaign": str(tmp_path / "ci"), "json": str(tmp_path / "check.json")},
        "stages": ["run", "check"],
    }


def test_gate_exits_1_on_a_deliberately_broken_parameter(tmp_path):
    # reels with 25x their inertia (tests/data/broken_gate.toml): the final spin misses by ~50 %
    rc = run_pipeline(ROOT / "pipelines" / "ci.toml", _overrides(tmp_path, ROOT / "tests/data/broken_gate.toml", 4))
    assert rc == 1
    assert (tmp_path / "check.json").exists()


def test_broken_pipeline_is_never_a_verdict(tmp_path):
    rc = run_pipeline(ROOT / "pipelines" / "ci.toml", _overrides(tmp_path, tmp_path / "missing.toml", 4))
    assert rc == 2
