"""Nominal-program figures for docs/MODEL.md (sections 1-2): Table 1 readings, l0 and T_min dependence,
unequal masses.  Prints plain-text tables; run: .venv/bin/python studies/nominal_study.py"""

from mc.model.case import load_case
from mc.model.nominal import aperiodicity, compute_nominal


def row(label, c):
    s = compute_nominal(c).summary
    print(
        f"{label:<34} {s.tau_e:7.4f} {s.l_te_m:8.2f} {s.omega_final:9.5f} {s.omega_final_rel:9.5f} "
        f"{s.omega_final_analytic:9.5f} {s.t99_s:7.1f} {s.tension_max_N:8.3f} {s.ldot_min_after_te_mps:9.2e} "
        f"{aperiodicity(c).ratio:9.4g}"
    )


def main():
    base = load_case("paper_table")
    print(
        f"{'case':<34} {'tau_e':>7} {'l(t_e)':>8} {'Om_abs':>9} {'Om_rel':>9} {'Om(3.8)':>9} {'t99':>7} "
        f"{'Tmax':>8} {'min ldot':>9} {'4mp/9w2':>9}"
    )
    row("paper_table (p=0.15, w=15)", base)
    row("Table 1 literal (p=15, w=0.15)", base.replace(p_kgps2=15.0, w_kgps=0.15))
    for l0 in (0.05, 0.1, 0.25, 0.5, 1.0):
        row(f"l0 = {l0} m", base.replace(l0_m=l0))
    for tmin in (0.0, 0.01, 0.05, 0.1, 0.2):
        row(f"T_min = {tmin} N", base.replace(T_min_N=tmin))
    row("masses 8/10/12 kg", base.replace(masses_kg=(8.0, 10.0, 12.0)))
    for te in (140.0, 160.0):
        row(f"t_e = {te} s", base.replace(t_e_s=te))


if __name__ == "__main__":
    main()
