"""docs/INPUTS.md cannot drift from the code: every key a parser accepts is described, nothing else is, and
the file is exactly what ``python -m mc.cli.inputs_doc`` writes from the parsers' tables."""

from pathlib import Path

from mc.cli.inputs_doc import PIPELINE_WORDS, WORDS, code_keys, render

ROOT = Path(__file__).resolve().parents[2]


def test_every_parser_key_is_described_and_nothing_else():
    keys = code_keys()
    for kind, have in keys.items():
        words = set(PIPELINE_WORDS if kind == "pipeline" else WORDS[kind])
        assert have == words, f"{kind}: undocumented {sorted(have - words)}, stale {sorted(words - have)}"


def test_inputs_md_is_generated_from_the_code():
    text = (ROOT / "docs" / "INPUTS.md").read_text()
    assert text == render(), "docs/INPUTS.md is stale: python -m mc.cli.inputs_doc > docs/INPUTS.md"
    from mc.model.case import Case

    for f in Case.__dataclass_fields__:
        assert f"| `{f}` |" in text
