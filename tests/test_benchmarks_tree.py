"""benchmarks/ is a toolbox that runs on any machine (issue 28), the one-off studies are apart in studies/:
a README in each lists its scripts, and no file there names an absolute path of one machine or a commit (a
figure's provenance is the command that prints it, run side by side; old commits go stale)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
STUDIES = ROOT / "studies"
FOLDERS = (BENCH, STUDIES)

ABSOLUTE = re.compile(r"(?<![\w.~$])/(?:work|home|root|tmp|Users|mnt|opt|srv|scratch|var/tmp)/")
"""A path rooted at a machine's folders (``/tmp/x``, ``/home/me``); ``ROOT / "x"`` and URLs do not match."""
COMMIT = re.compile(r"(?<![\w#])(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}(?![\w])")
"""A git object name: 7 to 40 lowercase hex digits with at least one letter and one digit."""


def _files():
    return sorted(p for d in FOLDERS for p in d.rglob("*") if p.is_file() and "__pycache__" not in p.parts)


def _hits(pattern: re.Pattern, text: str) -> list[str]:
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        if "://" in line:
            line = re.sub(r"\w+://\S+", "", line)  # URLs carry hashes and paths of their own
        out += [f"{i}: {m.group(0)}" for m in pattern.finditer(line)]
    return out


def test_benchmarks_and_studies_have_a_readme_naming_every_script():
    for folder in FOLDERS:
        readme = (folder / "README.md").read_text(encoding="utf-8")
        missing = [p.name for p in folder.glob("*.py") if p.name not in readme and p.stem not in readme]
        assert not missing, f"{folder.name}/README.md does not list: {missing}"


def test_no_absolute_path_or_commit_under_benchmarks_or_studies():
    bad = {}
    for p in _files():
        text = p.read_text(encoding="utf-8", errors="replace")
        hits = _hits(ABSOLUTE, text) + _hits(COMMIT, text)
        if hits:
            bad[p.relative_to(ROOT).as_posix()] = hits
    assert not bad, f"absolute paths or commit names under benchmarks/ or studies/: {bad}"


def test_the_patterns_see_what_they_look_for():
    assert _hits(ABSOLUTE, "out = /tmp/rr; x = ROOT / 'tmp'; see https://a.org/home/x") == ["1: /tmp/"]
    assert _hits(COMMIT, "run e124d6b, not 1234567 or deadbeef or 0x5f3a2c1 or #abc1234") == ["1: e124d6b"]
