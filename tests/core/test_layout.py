"""The declared layouts of mc/core/geo_layout.py (rows of name, size, unit, doc; mc/core/layout.py): the
derived offsets are the hand-numbered ones the kernels were compiled with, no two rows overlap, every row
fits its array, no kernel reads past a block by a literal index, and docs/ARCHITECTURE.md holds the tables
printed from the same rows."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from mc.core import geo_layout as gl
from mc.core.layout import Alias, Layout, Row

ROOT = Path(__file__).resolve().parents[2]

# the hand-numbered offsets of mc/core/geo_layout.py before the layouts were declared: the declared rows
# must give exactly these (benchmarks/fingerprint.py then prints the same lines)
PINNED = dict(
    N_STATE=60, N_MODES=7, N_EVENTS=9, SAT_STRIDE=18, OFF_RHO=0, OFF_V=3, OFF_E=6, OFF_W=15, OFF_REEL=54,
    MODE_THRUST=0, MODE_TAUT=1, MODE_REEL_FREE=4,
    W_FRONT=0, W_BACK=9, W_DR=18, W_LEN=27, W_FORCE=30, W_TORQUE=39, W_ALPHA=48, W_ALPHA_PREV=51, W_WRAP=54,
    W_ANGLES=48, W_OUT_CURSOR=57, W_DDR=58, W_ILEN=67, N_WORK=72,
    P_MU=0, P_R0=1, P_NORB=2, P_COSI=3, P_SINI=4, P_MASS=5, P_J=8, P_AFRONT=17, P_ABACK=26, P_FDIR=35, P_CS=44,
    P_ME=45, P_PG=46, P_WG=47, P_UMIN=48, P_UMAX=49, P_STOPSLACK=50, P_TSETTLE=51, P_TAB_T0=52, P_TAB_DT=53,
    P_TAB_N=54, P_CD=55, P_TAB=56, N_PARAMS_FIXED=56,
    S_ALPHA_MAX_ALL=0, S_APREV_DEV_MAX_ALL=1, S_ALPHA_MAX_AFTER=2, S_APREV_DEV_MAX_AFTER=3, S_WRAP_MAX_AFTER=4,
    S_TMAX=5, S_TMIN_AFTER=6, S_DMIN=7, S_SLACK_AFTER=8, S_SLACK_ALL=9, S_LOCK_T=10, S_LOCKS=13, S_UNLOCKS=14,
    S_WMAX=15, S_FIRST_SLACK_T=16, S_LAST_SLACK_T=17, S_STOPS_K=18, S_RESTARTS_K=21, S_SLACK_K=24, S_TMAX_K=27,
    S_TMAX_T_K=30, S_UPUSH_MAX_K=33, S_UBRAKE_MAX_K=36, S_LDOT_MAX_K=39, S_POWER_MAX_K=42, S_FIRST_STOP_T=45,
    S_LAST_RESTART_T=46, S_HT_ALPHA_MAX_ALL=47, S_HT_ALPHA_MAX_AFTER=48, S_HT_APREV_MIN_ALL=49,
    S_HT_APREV_MAX_ALL=50, S_HT_APREV_MIN_AFTER=51, S_HT_APREV_MAX_AFTER=52, S_HT_WRAP_MAX_AFTER=53, S_TMIN_ALL=54,
    N_STATS=55, S_EXT=55, EXT_T=0, EXT_ALPHA=3, EXT_APREV=6, N_EXT_CH=9,
    PK_T=0, PK_ALPHA=3, PK_APREV_MAX=6, PK_APREV_MIN=9, PK_WRAP=12, PK_W=15, N_PEAKS=18,
)  # fmt: skip


def _sizes():
    """Size of every declared block by name (rows and aliases of all layouts)."""
    out = {}
    for layout in gl.LAYOUTS:
        out.update({r.name: r.size for r in layout.rows})
        out.update({a.name: layout.alias_span(a)[1] for a in layout.aliases})
    return out


def test_declared_offsets_are_the_hand_numbered_ones():
    assert {k: getattr(gl, k) for k in PINNED} == PINNED
    for layout in gl.LAYOUTS:
        assert all(type(v) is int for v in layout.constants().values())  # plain ints: numba freezes them


def test_rows_do_not_overlap_and_fit_their_arrays():
    for layout in gl.LAYOUTS:
        end = 0
        for r in sorted(layout.rows, key=lambda r: layout.offsets[r.name]):
            start = layout.offsets[r.name]
            assert start >= end, (layout.array, r.name)  # no overlap
            end = start + r.size
        assert end == layout.size == sum(r.size for r in layout.rows)  # no gap, no overflow
        for a in layout.aliases:
            off, size = layout.alias_span(a)
            assert 0 <= off and off + size <= layout.size
        if layout.tails:
            assert getattr(gl, layout.tails[0].name, layout.size) == layout.size  # the first tail: after them
    assert gl.N_STATE == gl.OFF_SAT + gl.N_SAT * gl.SAT_STRIDE + 2 * gl.N_SAT == gl.STATE.size
    assert gl.W_ANGLES == gl.W_ALPHA and gl.WORK.alias_span(gl.WORK.aliases[0]) == (gl.W_ALPHA, 9)


def test_the_model_allocates_what_its_layouts_declare():
    from mc.core import models

    m = models.MODEL_GEOCENTRIC
    assert models.n_work(m) == gl.N_WORK
    assert models.n_events(m) == gl.N_EVENTS
    assert models.n_peaks(m) == gl.N_PEAKS


def test_every_layout_constant_is_a_declared_row():
    # an offset numbered by hand beside the rows would escape the checks above
    declared = set()
    for layout in gl.LAYOUTS:
        declared |= set(layout.constants())
    prefixes = ("P_", "S_", "W_", "OFF_", "MODE_", "PK_", "EXT_")
    loose = {k for k, v in vars(gl).items() if k.startswith(prefixes) and type(v) is int} - declared
    assert not loose


def test_no_kernel_reads_past_a_block_by_a_literal_index():
    # BLOCK + k with a literal k indexes inside the block (k < its size); k == size only as the exclusive
    # end of a slice or a range
    sizes = _sizes()
    bad = []
    for path in sorted((ROOT / "mc").rglob("*.py")):
        tree = ast.parse(path.read_text())
        ends = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Slice) and node.upper is not None:
                ends.add(id(node.upper))
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "range" and len(node.args) >= 2:
                ends.add(id(node.args[1]))
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.BinOp)
                and isinstance(node.op, ast.Add)
                and isinstance(node.left, ast.Name)
                and node.left.id in sizes
                and isinstance(node.right, ast.Constant)
                and type(node.right.value) is int
            ):
                k, size = node.right.value, sizes[node.left.id]
                if not (0 <= k < size or (k == size and id(node) in ends)):
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.left.id} + {k} (size {size})")
    assert not bad


def test_a_layout_refuses_repeated_rows_and_bad_aliases():
    with pytest.raises(ValueError):
        Layout("x", "N_X", [Row("X_A", 2, "m", ""), Row("X_A", 1, "m", "")])
    with pytest.raises(ValueError):
        Layout("x", "N_X", [Row("X_A", 0, "m", "")])
    with pytest.raises(ValueError):
        Layout("x", "N_X", [Row("X_A", 2, "m", ""), Row("X_B", 1, "m", "")], aliases=[Alias("X_AB", "X_B", "X_A", "")])
    lay = Layout(
        "x", "N_X", [Row("X_A", 2, "m", ""), Row("X_B", 3, "m", "")], aliases=[Alias("X_AB", "X_A", "X_B", "")]
    )
    assert lay.constants() == {"X_A": 0, "X_B": 2, "X_AB": 0, "N_X": 5}


def test_stopslack_is_an_enum_of_the_float_parameter():
    assert [int(v) for v in gl.StopSlack] == [0, 1, 2]
    assert (gl.STOPSLACK_NEVER, gl.STOPSLACK_ON_SLACK, gl.STOPSLACK_TWO_EVENTS) == (0.0, 1.0, 2.0)


def test_architecture_md_holds_the_generated_layout_tables():
    # regenerate with: python -m mc.core.geo_layout --write docs/ARCHITECTURE.md
    assert gl.markdown_tables() in (ROOT / "docs" / "ARCHITECTURE.md").read_text()
