"""Parameter study of the faithful geocentric model on the paper's case (docs/MODEL.md section 5).

Maps where the triangle forms over the quantities the paper leaves open or that plausibly decide it:
the tension floor T_min of the nominal program, the satellite diameter D, the initial tether length
l0 and the reel inertia m_e; prints one row per case (final spin against the nominal program's, sides,
alpha, slack/stop events, cost).  Run: .venv/bin/python studies/deploy_study.py [--quick]
"""

import argparse
import itertools
import time

from mc.model.case import load_case
from mc.model.simulate import nominal_program_for, run_case


def row(label, case):
    prog = nominal_program_for(case)
    t0 = time.perf_counter()
    s = run_case(case, prog).summary
    wall = time.perf_counter() - t0
    om_nom = prog.summary.omega_final
    dev = (s["omega_final"] / om_nom - 1) * 100 if s["status"] == 0 else float("nan")
    sides = "/".join(f"{s[f'side_final_{k}']:.1f}" for k in (1, 2, 3))
    print(
        f"{label:<34} {str(s['formed']):<6} {s['omega_final']:9.5f} {om_nom:9.5f} {dev:7.1f} {sides:>17} "
        f"{s['alpha_max_deg']:6.1f} {s['alpha_max_all_deg']:6.1f} {s['slack_events_total']:7d} "
        f"{s['slack_events_after_deploy']:5d} {s['rhs_evals']:9d} {wall:6.2f}",
        flush=True,
    )
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="a smaller grid")
    args = ap.parse_args(argv)
    base = load_case("paper_table")
    print(
        f"{'case':<34} {'formed':<6} {'omega':>9} {'nominal':>9} {'dev%':>7} {'sides m':>17} "
        f"{'a_aft':>6} {'a_all':>6} {'slack':>7} {'aft':>5} {'rhs':>9} {'wall s':>6}"
    )
    row("paper_table", base)
    T_mins = (0.01, 0.1, 0.3) if args.quick else (0.01, 0.05, 0.1, 0.2, 0.3, 0.4)
    Ds = (0.1, 0.25, 0.5) if args.quick else (0.1, 0.25, 0.5, 1.0)
    for T_min, D in itertools.product(T_mins, Ds):
        row(f"T_min={T_min} N, D={D} m", base.replace(T_min_N=T_min, D_m=D))
    for l0 in (0.1, 1.0, 5.0):
        row(f"l0={l0} m", base.replace(l0_m=l0))
    for me in (0.05, 1.0, 5.0):
        row(f"m_e={me} kg", base.replace(m_e_kg=me))
    row("reel force clamped U>=0 (D10)", base.replace(U_min_N=0.0))
    row("no reel stop on slack", base.replace(reel_stop_on_slack=False))
    row("impulses at attachments (5.2 lit.)", base.replace(sep_impulse_at_attachment=True))
    row("rtol 1e-9", base.replace(rtol=1e-9))


if __name__ == "__main__":
    main()
