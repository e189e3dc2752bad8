"""Case parsing/validation and the CLI's error contract (one line, exit 2, nothing written)."""

import json
import subprocess
import sys

import pytest

from mc.model.case import Case, CaseError, apply_overrides, case_from_dict, load_case, param_table
from mc.cli import main


def test_builtin_case_loads():
    c = load_case("paper_table")
    assert c.masses_kg == (10.0, 10.0, 10.0) and c.t_e_s == 150.0
    assert c.C_s_N == pytest.approx(25e9 * 3.141592653589793 * 0.3e-3**2, rel=1e-12)


@pytest.mark.parametrize(
    "data, key",
    [
        ({"masses_kg": [10, -1, 10]}, "masses_kg[1]"),
        ({"massez_kg": [10, 10, 10]}, "massez_kg"),
        ({"masses_kg": [10, 10]}, "masses_kg"),
        ({"t_e_s": "soon"}, "t_e_s"),
        ({"l0_m": 600.0}, "l0_m"),
        ({"U_min_N": 1.0, "U_max_N": 0.5}, "U_min_N"),
        ({"U_min_N": float("inf")}, "U_min_N"),
        ({"U_max_N": float("nan")}, "U_max_N"),
        ({"t_e_s": float("inf")}, "t_e_s"),
        ({"brake_only_force": True}, "brake_only_force"),
    ],
)
def test_bad_values_name_the_key(data, key):
    with pytest.raises(CaseError) as e:
        case_from_dict(data, "file.toml")
    msg = str(e.value)
    assert msg.startswith("file.toml: ") and key in msg and "\n" not in msg


def test_overrides():
    c = apply_overrides(load_case("paper_table"), ["t_e_s=140", "masses_kg=[8,10,12]"])
    assert c.t_e_s == 140.0 and c.masses_kg == (8.0, 10.0, 12.0)


def test_reel_force_limits_default_unlimited_and_accept_inf():
    c = Case()
    assert (c.U_min_N, c.U_max_N) == (-float("inf"), float("inf"))  # (4.5) as printed
    c = apply_overrides(load_case("nominal"), ["U_min_N=-inf", "U_max_N=10"])
    assert c.U_min_N == -float("inf") and c.U_max_N == 10.0
    assert apply_overrides(c, ["U_min_N=0"]).U_min_N == 0.0


def test_params_lists_every_field_with_source():
    rows = param_table(Case())
    assert {r["name"] for r in rows} >= {"masses_kg", "p_kgps2", "T_min_N", "D_m"}
    assert all(r["source"] and r["unit"] for r in rows)


def test_cli_bad_input_exit_2(tmp_path, capsys):
    out = tmp_path / "x.parquet"
    rc = main(["nominal", "--set", "masses_kg=[1,2]", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "masses_kg" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
    bad = tmp_path / "bad.toml"
    bad.write_text("t_e_s = -3\n")
    rc = main(["nominal", "--case", str(bad), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and str(bad) in err and "t_e_s" in err and not out.exists()


def test_cli_nominal_json(tmp_path, capsys):
    out = tmp_path / "p.parquet"
    assert main(["nominal", "--json", "--out", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in (
        "tau_e",
        "l_te_m",
        "thetadot_te",
        "omega_final",
        "omega_final_rel",
        "omega_final_analytic",
        "t99_s",
        "tension_max_N",
        "propellant_kg",
        "aperiodic",
    ):
        assert k in d
    assert out.exists()


def test_cli_help_works():
    for args in (["--help"], ["nominal", "--help"], ["params", "--help"]):
        r = subprocess.run([sys.executable, "-m", "mc", *args], capture_output=True, text=True)
        assert r.returncode == 0 and "usage" in r.stdout


def test_cli_simulate_json_and_history(tmp_path, capsys):
    import pyarrow.parquet as pq

    out = tmp_path / "h.parquet"
    assert (
        main(
            ["simulate", "--case", "nominal", "--set", "t_end_s=300", "--set", "n_out=31", "--out", str(out), "--json"]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    for k in (
        "status",
        "omega_final",
        "omega_final_rel",
        "side_final_m",
        "alpha_max_deg",
        "alpha_prev_dev_max_deg",
        "tension_max_N",
        "tension_min_after_deploy_N",
        "steps",
        "rhs_evals",
        "wall_s",
        "formed",
    ):
        assert k in d, k
    assert d["status"] == 0 and len(d["side_final_m"]) == 3
    t = pq.read_table(out)
    units = json.loads(t.schema.metadata[b"tether_mc.units"])
    assert units["T_1_N"] == "N" and t.num_rows == 31 and "alpha_prev_3_deg" in t.column_names


def test_cli_simulate_bad_key_exit_2(tmp_path, capsys):
    out = tmp_path / "h.parquet"
    assert main(["simulate", "--set", "D_m=-1", "--out", str(out)]) == 2
    assert "D_m" in capsys.readouterr().err and not out.exists()
