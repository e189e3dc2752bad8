"""`mc report`: the HTML report on a synthetic campaign, rendered in headless Chromium.

The browser test uses Debian's chromium at /usr/bin/chromium; when missing it runs the
project's installer .ci/install-chromium.sh (installs as root, exits 0 otherwise) and skips
only if chromium still cannot be found.  Set MC_REPORT_SCREENSHOT=/path.png to keep the
page screenshot for a person to look at.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.helpers.fake_campaign import make_fake_campaign
from mc.cli import main as report_main
from mc.analysis.html import make_report

ROOT = Path(__file__).resolve().parents[2]
REQ = ROOT / "pipelines" / "requirements.toml"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

IMGCHECK_JS = """<script>
window.addEventListener('load', function () {
  var r = [];
  for (var i = 0; i < document.images.length; i++) {
    var im = document.images[i];
    r.push({src: im.getAttribute('src'), complete: im.complete, w: im.naturalWidth, h: im.naturalHeight});
  }
  var pre = document.createElement('pre');
  pre.id = 'imgcheck';
  pre.textContent = 'IMG' + 'RESULT' + JSON.stringify(r) + 'END' + 'RESULT';
  document.body.appendChild(pre);
});
</script>"""


def find_chromium() -> str | None:
    for c in ("/usr/bin/chromium", shutil.which("chromium") or "", shutil.which("chromium-browser") or ""):
        if c and os.access(c, os.X_OK):
            return c
    return None


@pytest.fixture(scope="session")
def chromium():
    exe = find_chromium()
    if exe is None:
        script = ROOT / ".ci" / "install-chromium.sh"
        if script.is_file():
            subprocess.run(["bash", str(script)], check=False, timeout=900)
        exe = find_chromium()
    if exe is None:
        pytest.skip(
            "chromium not found at /usr/bin/chromium nor on PATH, and .ci/install-chromium.sh "
            "could not install it (not root or no apt-get)"
        )
    return exe


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    base = tmp_path_factory.mktemp("rep")
    info = make_fake_campaign(
        base / "runs" / "fake", 160, n_t=61, chunk_size=50, violate={"failed": [3, 77], "spin": [5], "slack": [9]}
    )
    out = base / "reports" / "fake"
    r = make_report(info["path"], out, REQ, nominal=info["nominal"], n_boot=30, campaign_arg="runs/fake")
    return info, out, r


def test_report_files(report):
    info, out, r = report
    idx = out / "index.html"
    assert r.index == idx and idx.is_file()
    text = idx.read_text()
    srcs = re.findall(r"<img src='([^']+)'", text)
    assert len(srcs) == len(r.images) >= 14
    for s in srcs:
        p = out / s
        assert p.is_file() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", s
    for must in (
        "envelope_alpha.png",
        "envelope_alpha_prev.png",
        "envelope_tension.png",
        "envelope_length.png",
        "envelope_omega.png",
        "hist_criteria.png",
        "hist_outputs.png",
        "tornado_omega_final.png",
        "scatter_omega_final.png",
        "inputs.png",
        "effects.png",
        "convergence.png",
    ):
        assert must in srcs
    # self-contained: no external resources, no scripts
    assert "http://" not in text and "https://" not in text and "<script" not in text
    assert "<link" not in text
    # identity, verdict and worst runs with their rerun command
    assert "Dispersion report: fake" in text and "paper_table" in text and "FAIL" in text
    assert "mc rerun runs/fake --run 3 --out" in text and "mc rerun runs/fake --run 77" in text
    assert "mc rerun runs/fake --run 5 " in text  # spin violation: lowest margin
    worst = text[text.index('id="worst"') :]
    assert worst.index("--run 3 ") < worst.index("--run 5 ")  # failed runs first
    assert "no_slack" in text and "Clopper-Pearson" in text
    assert r.check.overall.k == 4
    assert any("nominal from" in n for n in r.notes)


def test_report_cli_without_nominal_or_histories(tmp_path, capsys):
    info = make_fake_campaign(tmp_path / "runs" / "x", 40, histories=False)
    out = tmp_path / "reports" / "x"
    rc = report_main(["report", str(info["path"]), "--out", str(out), "--n-boot", "10"])
    assert rc == 0 and (out / "index.html").is_file()
    text = (out / "index.html").read_text()
    assert "no histories" in text and "envelope_" not in text and "hist_criteria.png" in text
    assert capsys.readouterr().out.strip().endswith("index.html")
    assert report_main(["report", str(tmp_path / "none"), "--out", str(out)]) == 2
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("nonsense = [")
    assert report_main(["report", str(info["path"]), "--out", str(out), "--requirements", str(bad)]) == 2
    assert "bad.toml: invalid TOML" in capsys.readouterr().err


def test_report_renders_in_chromium(report, chromium, tmp_path):
    info, out, r = report
    page = out / "_imgcheck.html"
    page.write_text((out / "index.html").read_text().replace("</body>", IMGCHECK_JS + "</body>"))
    flags = CHROMIUM_FLAGS + [f"--user-data-dir={tmp_path / 'profile'}"]
    try:
        dom = subprocess.run(
            [
                chromium,
                *flags,
                "--allow-file-access-from-files",
                "--virtual-time-budget=15000",
                "--dump-dom",
                page.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        )
    finally:
        page.unlink()
    m = re.search(r"IMGRESULT(.*?)ENDRESULT", dom.stdout, re.S)
    assert m, f"no image results in the DOM (rc={dom.returncode}): {dom.stderr[-800:]}"
    res = json.loads(html.unescape(m.group(1)))
    assert len(res) == len(r.images)
    bad = [x for x in res if not (x["complete"] and x["w"] > 0 and x["h"] > 0)]
    assert not bad, f"images that did not load: {bad}"
    shot = tmp_path / "report.png"
    subprocess.run(
        [
            chromium,
            *flags,
            "--hide-scrollbars",
            "--window-size=1200,2600",
            "--virtual-time-budget=15000",
            f"--screenshot={shot}",
            (out / "index.html").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert shot.is_file() and shot.stat().st_size > 10000 and shot.read_bytes()[:4] == b"\x89PNG"
    keep = os.environ.get("MC_REPORT_SCREENSHOT")
    if keep:
        Path(keep).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, keep)


def test_report_sections_for_an_engineer(report):
    """Drivers section (inputs and internal diagnostics, regimes, the PRCC rule), reel demand against the
    requirements' mechanism limits, base case table, worst runs with failing criteria first."""
    info, out, r = report
    text = (out / "index.html").read_text()
    assert "What drives the results" in text and "strongest driver" in text
    assert "PRCC is shown when there are &gt;= 10 completed runs per varying input" in text
    assert "drivers_spearman.png" in text and "drivers_regime.png" in text
    assert "Reel demand" in text and "reel_force_limit_N = 10" in text
    assert "differ from the paper" in text
    assert "failing criteria" in text and "Left: 0 .. 160 s" in text


def test_first_screen_margins_and_exceeded_limits(report):
    """The answer comes first: badge, margins table, binding criterion with its rerun command, and the
    exceeded non-criterion limits beside them, before the table of contents and any provenance."""
    info, out, r = report
    text = (out / "index.html").read_text()
    top = text[: text.index("<nav class=toc>")]
    assert "class='verdict FAIL'" in top or "class='verdict INCONCLUSIVE'" in top or "class='verdict PASS'" in top
    assert "<table class=margins>" in top and "margin (% of band)" in top
    for c in r.check.criteria:
        assert f"<td title='{html.escape(c.reason)}'><b>{c.name}</b></td>" in top  # the reason as tooltip
    failing = sorted((c for c in r.check.criteria if c.k), key=lambda c: -c.k)
    if failing:  # the most-failed criterion is named on the first screen with its reason, counted as mc check does
        n = f"{len(failing)} failing requirement{'' if len(failing) == 1 else 's'}"
        assert f"{n}: <b>{failing[0].name}</b> ({failing[0].k} runs): {html.escape(failing[0].reason)}" in top
        assert f"; {n}: {failing[0].name} ({failing[0].k} run" in r.check.verdict_line()
    b = r.check.binding
    assert f"Binding criterion (smallest margin): <b>{b.name}</b>" in top and f"--run {b.worst_run} " in top
    # inputs are named with their component in every table (mc.outputs.input_label), never bare
    assert "<td>omega0_radps_3 (z orbit normal)</td>" in text and "<td>omega0_radps_3</td>" not in text
    assert "aside class=warn" in top
    for e in r.check.exposures:
        if e.count:
            assert f"<span class=count>{e.count}</span>" in top
    assert "git revision" not in top and text.index("git revision") > text.index('id="appendix"')
    for k in ("verdict", "worst", "envelopes", "histograms", "inputs", "statistics", "appendix"):
        assert f"href='#{k}'" in text and f'id="{k}"' in text
    assert "Clopper-Pearson keeps its coverage under LHS" in text or "random (i.i.d. runs)" in text
    assert "Seed <b>0</b>" in text


def _numeric_tick(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return bool(re.fullmatch(r"\$.*\$", t))


def _unit_ok(label: str) -> bool:
    return bool(re.search(r"\([^()]+\)\s*$", label.strip()))


def test_every_figure_axis_has_units(tmp_path, monkeypatch):
    """Reads every figure the report saves (matplotlib objects, before savefig): each visible axis that shows
    numbers has a label ending in '(unit)'; categorical axes (text tick labels) are exempt."""
    import matplotlib.pyplot as plt
    from mc.analysis import figure_io

    bad, seen = [], []
    orig = figure_io.save_figure

    def check_save(fig, out_dir, name, **kw):
        seen.append(name)
        for ax in fig.axes:
            if not ax.axison or not (ax.lines or ax.patches or ax.collections or ax.images or ax.texts):
                if not getattr(ax, "_mc_secondary", False) and not ax.get_xlabel():
                    continue
            for which, lab, ticks in (
                ("x", ax.get_xlabel(), ax.get_xticklabels()),
                ("y", ax.get_ylabel(), ax.get_yticklabels()),
            ):
                axis = ax.xaxis if which == "x" else ax.yaxis
                if not axis.get_visible() or not any(t.get_text() for t in ticks) and not lab:
                    continue
                texts = [t.get_text().replace("\u2212", "-") for t in ticks if t.get_text()]
                categorical = texts and not all(_numeric_tick(t) for t in texts)
                if categorical:
                    continue
                if not _unit_ok(lab):
                    bad.append(f"{name}: {which} axis {lab!r} of {ax.get_title()!r}")
        return orig(fig, out_dir, name, **kw)

    monkeypatch.setattr(figure_io, "save_figure", check_save)
    info = make_fake_campaign(
        tmp_path / "runs" / "u", 120, n_t=41, chunk_size=60, design="lhs", violate={"failed": [3], "spin": [5]}
    )
    make_report(info["path"], tmp_path / "rep", REQ, n_boot=10)
    plt.close("all")
    assert len(seen) >= 12
    assert not bad, "axes without units:\n" + "\n".join(bad)
