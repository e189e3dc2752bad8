"""The inputs section: the dispersion spec as the manifest recorded it (:class:`SpecView`), one row per
dispersed parameter with its distribution and the reason the spec's comments give."""

from __future__ import annotations

import math
from dataclasses import dataclass
from html import escape as esc

from ..dataset_reader import Campaign


@dataclass
class SpecView:
    """What the report needs of the campaign's dispersion spec, read from the manifest (``spec.parsed``,
    ``units``, ``columns.inputs``, written by mc run): the analysis reads the dataset, never the spec layer."""

    base_name: str
    seed: int | None
    dispersed: list  # [(name, dist, components (dicts), columns, extra dict)]
    units: dict

    def input_columns(self) -> list[str]:
        return [c for d in self.dispersed for c in d[3]]

    def input_units(self) -> dict:
        return dict(self.units)


def spec_of(camp: Campaign) -> SpecView | None:
    """The campaign's dispersion spec as recorded in its manifest (None when the manifest lacks it)."""
    m = camp.manifest
    sp = m.get("spec") if isinstance(m.get("spec"), dict) else {}
    parsed = sp.get("parsed")
    if not isinstance(parsed, dict) or not isinstance(parsed.get("params"), dict):
        return None
    inputs = list(m.get("columns", {}).get("inputs", []) or camp.input_columns)
    units = (m.get("units") or {}).get("summary", {}) if isinstance(m.get("units"), dict) else {}
    names = [k for k, v in parsed["params"].items() if isinstance(v, dict) and v.get("dist") != "fixed"]
    owner = {}
    for c in inputs:  # each input column belongs to the longest parameter name it is, or starts with + '_'
        match = [n for n in names if c == n or c.startswith(n + "_")]
        if match:
            owner.setdefault(max(match, key=len), []).append(c)
    disp = [
        (
            n,
            parsed["params"][n].get("dist", "?"),
            list(parsed["params"][n].get("components", []) or []),
            owner.get(n, []),
            parsed["params"][n],
        )
        for n in names
    ]
    return SpecView(
        base_name=str(parsed.get("base", sp.get("base", "?"))),
        seed=parsed.get("seed"),
        dispersed=disp,
        units={c: units.get(c, "") for c in inputs},
    )


def spec_comments(text: str) -> dict:
    """Parameter name -> its reason: the comment lines right above its line in [params] and its inline
    comment; a parameter on the line right after another one without its own comment shares that one's."""
    import re

    out, block, in_params, prev = {}, [], False, None
    for line in text.splitlines():
        st = line.strip()
        if st.startswith("["):
            in_params, block, prev = st.startswith("[params]"), [], None
            continue
        if st.startswith("#"):
            block.append(st.lstrip("#").strip())
            prev = None
            continue
        m = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=", st)
        if m and in_params:
            inline = st.split("#", 1)[1].strip() if "#" in st.split("}")[-1] else ""
            why = " ".join(x for x in block + [inline] if x)
            out[m.group(1)] = why or (out.get(prev, "") if prev else "")
            prev = m.group(1)
        else:
            prev = None
        block = []
    return out


def dist_cells(d) -> tuple[str, str, str]:
    """(distribution, mean, sigma or bounds) of one SpecView entry (name, dist, components, columns, raw)."""
    _name, dist, comps, _cols, raw = d

    def one(c):
        kind = c.get("dist")
        if kind == "normal":
            mean, sig = float(c.get("mean", math.nan)), float(c.get("sigma", math.nan))
            trunc = [abs(float(c[k]) - mean) / sig for k in ("low", "high") if k in c and sig > 0]
            return (
                "normal" + (f", truncated at {max(trunc):.3g} sigma" if trunc else ""),
                f"{mean:.6g}",
                f"sigma {sig:.4g}",
            )
        if kind == "uniform":
            lo, hi = float(c["low"]), float(c["high"])
            return "uniform", f"{(lo + hi) / 2:.6g}", f"[{lo:.6g}, {hi:.6g}]"
        if kind == "fixed":
            return "fixed", f"{c.get('value')}", "-"
        return str(kind), "-", "-"

    if dist in ("normal", "uniform") and comps:
        random = [
            c for c in comps if not (c.get("dist") == "fixed" or (c.get("dist") == "normal" and not c.get("sigma")))
        ]
        cells = [one(c) for c in (random or comps[:1])]
        kinds = dict.fromkeys(c[0] for c in cells)
        means = list(dict.fromkeys(c[1] for c in cells))
        sig = list(dict.fromkeys(c[2] for c in cells))
        each = f" (each of {len(comps)})" if len(comps) > 1 and len(means) == 1 and len(sig) == 1 else ""
        return " / ".join(kinds) + each, ", ".join(means), ", ".join(sig)
    if dist in ("sphere", "cone"):
        what = (
            "direction uniform on the sphere"
            if dist == "sphere"
            else f"cone, half-angle {float(raw.get('half_angle_deg', 180.0)):g} deg"
        )
        return what, "-", "-"
    return str(dist), "-", "-"


def dispersion_html(camp: Campaign, spec, inputs_fig: str) -> str:
    m = camp.manifest
    text = m.get("spec", {}).get("text", "") if isinstance(m.get("spec"), dict) else ""
    if spec is None:
        return (
            f"<p class=note>the spec could not be parsed from the manifest: its text is in the "
            f"<a href='#appendix'>appendix</a></p>{inputs_fig}"
        )
    why = spec_comments(text)
    units = spec.input_units()
    rows = []
    for d in spec.dispersed:
        kind, mean, sig = dist_cells(d)
        cols = d[3]
        unit = units.get(cols[0], "") if cols else ""
        rows.append(
            f"<tr><td><b>{esc(d[0])}</b><br><span class=small>{esc(', '.join(cols[:3]))}"
            f"{' ...' if len(cols) > 3 else ''}</span></td><td>{esc(kind)}</td><td class=num>{esc(mean)}</td>"
            f"<td class=num>{esc(sig)}</td><td>{esc(unit)}</td><td class=small>{esc(why.get(d[0], ''))}</td></tr>"
        )
    return (
        f"<p>{len(spec.dispersed)} dispersed parameters ({len(spec.input_columns())} sampled input columns), "
        f"base case <code>{esc(spec.base_name)}</code>; the reasons are the spec's comments.</p>"
        "<table><tr><th>input</th><th>distribution</th><th>mean</th><th>sigma or bounds</th><th>unit</th>"
        f"<th>reason (from the spec)</th></tr>{''.join(rows)}</table>{inputs_fig}"
    )
