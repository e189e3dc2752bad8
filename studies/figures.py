"""Figures in the manner of Zabolotnov & Chen 2023 (Figs 2, 4, 5, 6) plus a stick-slip mechanism figure.

Time axes are in tau = omega_orb * t (the paper's dimensionless time, omega_orb = case.omega_orb_radps)
with seconds on a secondary (top) axis.

* ``fig2_program_<case>.png``  nominal program (planar Lagrange model, compute_nominal) of 'nominal'
  and 'paper_table': l_k, l_k', theta_k' (with the closed form (3.6)), T_k, and the satellites'
  trajectories in the orbital frame Cxy (x radial, y along-track), whole run and first 150 s.
* ``fig4_nominal.png``  geocentric run of 'nominal' (planar): alpha_1, alpha_1^(3) (alpha_prev_1),
  omega_z1, formation spin vs the program's theta'_k and (3.6), T_k vs the program's T_k, reels
  L_k vs l_nom,k.
* ``fig5_perturbed.png``  'paper_perturbed': alpha_1..3, body rates of satellite 2.
* ``fig6_perturbed.png``  'paper_perturbed': T_1..3 vs the program, formation spin vs nominal,
  Delta L'_1 = L_1' - l_1', trajectories relative to the formation's centre of mass in OXY.
* ``mech_paper_table.png``  'paper_table' stick-slip: alpha_k, T_k, L_k' vs l_k' over 0-100 s and zooms
  around t = 20 s, body rates, whole-run spin against the program.

Run: .venv/bin/python studies/figures.py [--out reports/figures] [--n-out 4001]
Prints one line per figure written and headline numbers per case.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mc.model.case import load_case  # noqa: E402
from mc.model.nominal import closed_form_after_cutoff, compute_nominal  # noqa: E402
from mc.model.simulate import nominal_program_for, run_case  # noqa: E402

COLORS = ("tab:blue", "tab:orange", "tab:green")


# ------------------------------------------------------------------------------------------- helpers
def tau_axes(ax, w, xlabel=True):
    """Secondary top axis in seconds for an axis whose x is tau = w t."""
    sec = ax.secondary_xaxis("top", functions=(lambda x: x / w, lambda x: x * w))
    sec.set_xlabel("t, s", fontsize=7)
    sec.tick_params(labelsize=7)
    if xlabel:
        ax.set_xlabel(r"$\tau = \omega_{orb} t$", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.3)


def spin_inset(ax, w, tau_from=0.4):
    """Log y plus an inset zoomed on tau >= tau_from (the settled spin), with the same curves."""
    ax.set_yscale("log")
    ins = ax.inset_axes([0.42, 0.38, 0.55, 0.35])
    for ln in ax.get_lines():
        x, y = ln.get_xdata(), ln.get_ydata()
        sel = x >= tau_from
        ins.plot(
            x[sel], y[sel], color=ln.get_color(), ls=ln.get_linestyle(), lw=ln.get_linewidth(), alpha=ln.get_alpha()
        )
    ins.tick_params(labelsize=6)
    ins.grid(alpha=0.3)
    ins.ticklabel_format(axis="y", style="plain", useOffset=False)
    return ins


def label(ax, letter, text):
    ax.set_title(f"{letter}) {text}", fontsize=9, loc="left")


def save(fig, path, what):
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}  ({what})", flush=True)


def program_positions(prog):
    """Satellite positions (n, 3, 2) in the orbital frame Cxy relative to the centre of mass,
    rebuilt from l_k and theta_k (theta from the local vertical x towards y; tether k: sat k -> k+1)."""
    m = np.asarray(prog.case.masses_kg)
    e = np.stack([np.cos(prog.theta_rad), np.sin(prog.theta_rad)], axis=-1)  # (n, 3, 2)
    d1 = prog.l_m[:, 0, None] * e[:, 0]
    d2 = prog.l_m[:, 1, None] * e[:, 1]
    r1 = -(m[1] * d1 + m[2] * (d1 + d2)) / m.sum()
    return np.stack([r1, r1 + d1, r1 + d1 + d2], axis=1)


def closed_form_rel(prog, t):
    """(3.5)-(3.6) after cut-off from the program's mean state at t_e; theta' relative, 1/s."""
    case = prog.case
    w = case.omega_orb_radps
    i_e = int(np.searchsorted(prog.t_s, case.t_e_s))
    tt = t[t >= case.t_e_s]
    l, ld, Om = closed_form_after_cutoff(
        tt,
        case.t_e_s,
        float(prog.l_m[i_e].mean() - case.L_d_m),
        float(prog.ldot_mps[i_e].mean()),
        float(prog.thetadot_radps[i_e].mean() + w),
        case,
    )
    return tt, Om - w


def sim_arrays(res):
    f = res.full
    t = f["t_s"]
    A = lambda key: np.stack([f[key.format(k=k)] for k in (1, 2, 3)], axis=1)  # noqa: E731
    out = dict(
        t=t,
        alpha=A("alpha_{k}_deg"),
        alpha_prev=A("alpha_prev_{k}_deg"),
        T=A("T_{k}_N"),
        L=A("L_{k}_m"),
        Ld=A("Ldot_{k}_mps"),
        lnom=A("l_nom_{k}_m"),
        ldnom=A("ldot_nom_{k}_mps"),
        side=A("side_{k}_m"),
        omega=f["omega_radps"],
        omega_rel=f["omega_rel_radps"],
    )
    out["rho"] = np.stack([np.stack([f[f"rho_{k}_{a}_m"] for a in "xyz"], axis=1) for k in (1, 2, 3)], axis=1)
    out["w"] = np.stack([np.stack([f[f"w_{k}_{a}_radps"] for a in "xyz"], axis=1) for k in (1, 2, 3)], axis=1)
    return out


def headline(name, res, prog, ref_omega=None):
    s = res.summary
    om_p = prog.summary.omega_final
    txt = (
        f"  {name}: formed={s['formed']} omega_final={s['omega_final']:.5f} 1/s "
        f"(rel {s['omega_final_rel']:.5f}; program {om_p:.5f}, {100 * (s['omega_final'] / om_p - 1):+.1f} %"
    )
    if ref_omega is not None:
        txt += f"; nominal geocentric {ref_omega:.5f}, {100 * (s['omega_final'] / ref_omega - 1):+.1f} %"
    txt += (
        f") alpha_max after/all={s['alpha_max_deg']:.1f}/{s['alpha_max_all_deg']:.1f} deg "
        f"|alpha_prev-60| after/all={s['alpha_prev_dev_max_deg']:.1f}/{s['alpha_prev_dev_max_all_deg']:.1f} deg "
        f"slack after/total={s['slack_events_after_deploy']}/{s['slack_events_total']} "
        f"reel stops={s['reel_stops']} T_max={s['tension_max_N']:.2f} N "
        f"rhs={s['rhs_evals']} wall={s['wall_s']:.2f} s"
    )
    print(txt, flush=True)


# ------------------------------------------------------------------------------------------- figures
def fig2(case_name, out):
    case = load_case(case_name)
    prog = compute_nominal(case)
    w = case.omega_orb_radps
    t, tau = prog.t_s, prog.t_s * w
    fig, axs = plt.subplots(2, 3, figsize=(13, 7.5))
    ax = axs[0, 0]
    for k in range(3):
        ax.plot(
            tau,
            prog.l_m[:, k],
            color=COLORS[k],
            lw=1.2 if k == 0 else 0.8,
            ls=("-", "--", ":")[k],
            label=f"$l_{k + 1}$",
        )
    ax.set_ylabel("l, m")
    ax.legend(fontsize=7)
    label(ax, "a", "tether lengths")
    tau_axes(ax, w)
    ax = axs[0, 1]
    for k in range(3):
        ax.plot(tau, prog.ldot_mps[:, k], color=COLORS[k], ls=("-", "--", ":")[k], label=f"$l'_{k + 1}$")
    ax.set_ylabel("l', m/s")
    ax.legend(fontsize=7)
    label(ax, "b", "release rates")
    tau_axes(ax, w)
    ax = axs[0, 2]
    for k in range(3):
        ax.plot(
            tau,
            prog.thetadot_radps[:, k],
            color=COLORS[k],
            ls=("-", "--", ":")[k],
            label=rf"$\theta'_{k + 1}$ (rel. orbital frame)",
        )
    try:
        tt, om_cf = closed_form_rel(prog, t)
        ax.plot(tt * w, om_cf, "k--", lw=2, alpha=0.5, label="closed form (3.6)")
    except ValueError:
        pass
    ax.axvline(case.t_e_s * w, color="grey", lw=0.6)
    ax.set_ylabel(r"$\theta'$, 1/s")
    ax.legend(fontsize=7)
    label(ax, "c", "tether angular rates")
    tau_axes(ax, w)
    ax = axs[1, 0]
    for k in range(3):
        ax.plot(tau, prog.T_N[:, k], color=COLORS[k], ls=("-", "--", ":")[k], label=f"$T_{k + 1}$")
    ax.axhline(case.T_min_N, color="grey", lw=0.6, ls=":")
    ax.axvline(case.t_e_s * w, color="grey", lw=0.6)
    ax.set_ylabel("T, N")
    ax.legend(fontsize=7)
    label(ax, "d", f"tensions (3.1), T_min = {case.T_min_N} N")
    tau_axes(ax, w)
    P = program_positions(prog)
    for j, (ax, sel, ttl) in enumerate(
        (
            (axs[1, 1], slice(None), f"trajectories, 0-{t[-1]:.0f} s"),
            (axs[1, 2], t <= case.t_e_s, f"trajectories, 0-{case.t_e_s:.0f} s"),
        )
    ):
        for k in range(3):
            ax.plot(P[sel, k, 1], P[sel, k, 0], color=COLORS[k], lw=0.5, label=f"sat {k + 1}")
            ax.plot(P[sel, k, 1][-1], P[sel, k, 0][-1], "o", color=COLORS[k], ms=4)
        last = np.flatnonzero(sel)[-1]
        tri = np.vstack([P[last], P[last, :1]])
        ax.plot(tri[:, 1], tri[:, 0], "k-", lw=0.6, alpha=0.6)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("y (along-track), m", fontsize=8)
        ax.set_ylabel("x (radial), m", fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
        label(ax, "ef"[j], ttl + " (orbital frame, CM at 0)")
    fig.suptitle(
        f"Fig. 2 analogue: nominal program of '{case_name}' (planar Lagrange model); "
        f"final spin {prog.summary.omega_final_rel:.5f} 1/s rel. / {prog.summary.omega_final:.5f} abs.",
        fontsize=10,
    )
    save(fig, out / f"fig2_program_{case_name}.png", f"nominal program of {case_name}")
    s = prog.summary
    print(
        f"  program {case_name}: tau_e={s.tau_e:.4f} l(t_e)={s.l_te_m:.1f} m omega_final={s.omega_final:.5f} "
        f"(rel {s.omega_final_rel:.5f}) 1/s t99={s.t99_s:.0f} s T_max={s.tension_max_N:.2f} N",
        flush=True,
    )


def fig4(n_out, out):
    case = load_case("nominal").replace(n_out=n_out)
    prog = nominal_program_for(case)
    res = run_case(case, prog, full=True)
    d = sim_arrays(res)
    w = case.omega_orb_radps
    tau = d["t"] * w
    ptau = prog.t_s * w
    fig, axs = plt.subplots(2, 3, figsize=(13, 7.5))
    ax = axs[0, 0]
    ax.plot(tau, d["alpha"][:, 0], lw=0.6)
    ax.set_ylabel(r"$\alpha_1$, deg")
    label(ax, "a", r"$\alpha_1$ (tether 1 vs body $x_1$)")
    tau_axes(ax, w)
    ax = axs[0, 1]
    ax.plot(tau, d["alpha_prev"][:, 0], lw=0.6)
    ax.axhline(60, color="k", lw=0.6, ls="--")
    ax.set_ylabel(r"$\alpha_1^{(3)}$, deg")
    label(ax, "b", r"$\alpha_1^{(3)}$ (tether 3 vs body $x_1$)")
    tau_axes(ax, w)
    ax = axs[0, 2]
    for c, a in enumerate("xyz"):
        ax.plot(tau, d["w"][:, 0, c], lw=0.8 if a == "z" else 0.5, label=rf"$\omega_{{{a}1}}$")
    ax.set_ylabel("body rate, 1/s")
    ax.legend(fontsize=7)
    label(ax, "c", r"body rates of satellite 1")
    tau_axes(ax, w)
    ax = axs[1, 0]
    ax.plot(tau, d["omega_rel"], color="k", lw=1.2, label=r"formation spin (geocentric), rel.")
    for k in range(3):
        ax.plot(ptau, prog.thetadot_radps[:, k], color=COLORS[k], lw=0.8, ls="--", label=rf"program $\theta'_{k + 1}$")
    tt, om_cf = closed_form_rel(prog, prog.t_s)
    ax.plot(tt * w, om_cf, color="grey", lw=2.5, ls="--", alpha=0.5, label="closed form (3.6)")
    ax.set_ylabel("spin rel. orbital frame, 1/s")
    ax.legend(fontsize=6, loc="upper right")
    spin_inset(ax, w)
    label(ax, "d", "tether / formation angular rate")
    tau_axes(ax, w)
    ax = axs[1, 1]
    for k in range(3):
        ax.plot(tau, d["T"][:, k], color=COLORS[k], lw=0.6, label=f"$T_{k + 1}$ geocentric")
    ax.plot(ptau, prog.T_N[:, 0], "k--", lw=1.0, label="program $T$ (2.5)-(2.8)")
    ax.set_ylabel("T, N")
    ax.legend(fontsize=7)
    label(ax, "e", "tensions")
    tau_axes(ax, w)
    ax = axs[1, 2]
    for k in range(3):
        ax.plot(tau, d["L"][:, k], color=COLORS[k], lw=0.8, label=f"$L_{k + 1}$ (reel)")
    ax.plot(tau, d["lnom"][:, 0], "k--", lw=1.0, label=r"$l_{nom}$")
    ax2 = ax.twinx()
    for k in range(3):
        ax2.plot(tau, d["L"][:, k] - d["lnom"][:, k], color=COLORS[k], lw=0.5, alpha=0.6)
    ax2.set_ylabel(r"$L_k - l_{nom,k}$, m (thin)", fontsize=7)
    ax2.tick_params(labelsize=7)
    ax.set_ylabel("L, m")
    ax.legend(fontsize=7, loc="center right")
    label(ax, "f", "reel tracking")
    tau_axes(ax, w)
    fig.suptitle(f"Fig. 4 analogue: geocentric run of 'nominal' (planar, T_min = {case.T_min_N} N)", fontsize=10)
    save(fig, out / "fig4_nominal.png", "nominal geocentric run")
    headline("nominal", res, prog)
    return res


def fig56(n_out, out, ref_res):
    case = load_case("paper_perturbed").replace(n_out=n_out)
    prog = nominal_program_for(case)
    res = run_case(case, prog, full=True)
    d = sim_arrays(res)
    w = case.omega_orb_radps
    tau = d["t"] * w
    ptau = prog.t_s * w
    fig, axs = plt.subplots(2, 3, figsize=(13, 7.5))
    for k in range(3):
        ax = axs[0, k]
        ax.plot(tau, d["alpha"][:, k], color=COLORS[k], lw=0.5)
        ax.set_ylabel(rf"$\alpha_{k + 1}$, deg")
        label(ax, "abc"[k], rf"$\alpha_{k + 1}$, m = {case.masses_kg[k]:g} kg")
        tau_axes(ax, w)
    for c, a in enumerate("xyz"):
        ax = axs[1, c]
        ax.plot(tau, d["w"][:, 1, c], color="k", lw=0.5)
        ax.set_ylabel(rf"$\omega_{{{a}2}}$, 1/s")
        label(ax, "def"[c], rf"body rate $\omega_{{{a}2}}$ of satellite 2")
        tau_axes(ax, w)
    fig.suptitle(
        "Fig. 5 analogue: 'paper_perturbed' (m = 8/10/12 kg, omega0 = (0.1, -0.1, 0.1) 1/s, "
        f"dD/D = 0.1 along body {tuple(case.cm_offset_dir[0])}, |Jz-Jy|/Js = 0.1)",
        fontsize=10,
    )
    save(fig, out / "fig5_perturbed.png", "perturbed: alpha_k and body rates of sat 2")

    fig, axs = plt.subplots(2, 3, figsize=(13, 7.5))
    for k in range(3):
        ax = axs[0, k]
        ax.plot(tau, d["T"][:, k], color=COLORS[k], lw=0.5, label=f"$T_{k + 1}$ perturbed")
        ax.plot(ptau, prog.T_N[:, k], "k--", lw=1.0, label="program (nominal)")
        ax.set_ylabel(rf"$T_{k + 1}$, N")
        ax.legend(fontsize=7)
        label(ax, "abc"[k], f"tension $T_{k + 1}$")
        tau_axes(ax, w)
    ax = axs[1, 0]
    ax.plot(tau, d["omega"], color="tab:red", lw=1.0, label="perturbed (absolute)")
    rd = sim_arrays(ref_res)
    ax.plot(rd["t"] * w, rd["omega"], color="k", lw=1.0, label="nominal geocentric (absolute)")
    ax.plot(ptau, prog.thetadot_radps.mean(1) + w, "k--", lw=0.8, alpha=0.6, label="program theta'+omega_orb")
    ax.set_ylabel("formation spin, 1/s")
    ax.legend(fontsize=6, loc="upper right")
    label(ax, "d", "formation spin")
    spin_inset(ax, w)
    tau_axes(ax, w)
    ax = axs[1, 1]
    ax.plot(tau, d["Ld"][:, 0] - d["ldnom"][:, 0], color="k", lw=0.4)
    ax.set_ylabel(r"$\Delta L'_1 = L'_1 - l'_1$, m/s")
    label(ax, "e", r"reel rate error $\Delta L'_1$")
    tau_axes(ax, w)
    ax = axs[1, 2]
    m = np.asarray(case.masses_kg)
    rc = (d["rho"] * m[None, :, None]).sum(1) / m.sum()
    rel = d["rho"] - rc[:, None, :]
    for k in range(3):
        ax.plot(rel[:, k, 0], rel[:, k, 1], color=COLORS[k], lw=0.3, label=f"sat {k + 1}")
    ax.plot(0, 0, "k+", ms=8)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.tick_params(labelsize=7)
    ax.set_xlabel("X, m (geocentric OXY, CM at 0)", fontsize=8)
    ax.set_ylabel("Y, m", fontsize=8)
    ax.legend(fontsize=7, loc="upper right")
    label(ax, "f", "trajectories relative to the CM")
    fig.suptitle("Fig. 6 analogue: 'paper_perturbed', the reels track the nominal case's program", fontsize=10)
    save(fig, out / "fig6_perturbed.png", "perturbed: tensions, spin, reel error, trajectories")
    headline("paper_perturbed", res, prog, ref_omega=ref_res.summary["omega_final"])


def fig_mech(n_out, out, ref_res, t_zoom=20.0, half=2.0):
    base = load_case("paper_table")
    prog = nominal_program_for(base)  # the program of the full 2000 s case
    full = run_case(base.replace(n_out=n_out), prog, full=True)
    t0 = time.perf_counter()
    short = run_case(base.replace(t_end_s=100.0, n_out=20001), prog, full=True)
    wall_short = time.perf_counter() - t0
    t_fine = t_zoom + 0.2  # 0.1 ms grid on [0, t_zoom + 0.2 s]
    fine = run_case(base.replace(t_end_s=t_fine, n_out=int(round(t_fine / 1e-4)) + 1), prog, full=True)
    d, f, q = sim_arrays(short), sim_arrays(full), sim_arrays(fine)
    zq = q["t"] >= t_zoom - 0.2
    w = base.omega_orb_radps
    tau = d["t"] * w
    z = (d["t"] >= t_zoom - half) & (d["t"] <= t_zoom + half)
    pt = prog.t_s <= 100.0
    fig, axs = plt.subplots(4, 3, figsize=(14, 14))
    ax = axs[0, 0]
    for k in range(3):
        ax.plot(tau, d["alpha"][:, k], color=COLORS[k], lw=0.5, label=rf"$\alpha_{k + 1}$")
    ax.set_ylabel(r"$\alpha_k$, deg")
    ax.legend(fontsize=7)
    label(ax, "a", r"$\alpha_k$, 0-100 s")
    tau_axes(ax, w)
    ax = axs[0, 1]
    for k in range(3):
        ax.plot(tau, d["T"][:, k], color=COLORS[k], lw=0.4, label=f"$T_{k + 1}$")
    ax.plot(prog.t_s[pt] * w, prog.T_N[pt, 0], "k--", lw=1.0, label="program T")
    ax.set_ylabel("T, N")
    ax.legend(fontsize=7)
    label(ax, "b", "tensions, 0-100 s")
    tau_axes(ax, w)
    ax = axs[0, 2]
    for k in range(3):
        ax.plot(tau, d["Ld"][:, k], color=COLORS[k], lw=0.4, label=f"$L'_{k + 1}$")
    ax.plot(prog.t_s[pt] * w, prog.ldot_mps[pt, 0], "k--", lw=1.0, label="program l'")
    ax.set_ylabel("L', m/s")
    ax.legend(fontsize=7)
    label(ax, "c", "reel rates, 0-100 s")
    tau_axes(ax, w)
    ax = axs[1, 0]
    for k in range(3):
        ax.plot(tau[z], d["T"][z, k], color=COLORS[k], lw=0.6, label=f"$T_{k + 1}$")
    ax.plot(prog.t_s * w, prog.T_N[:, 0], "k--", lw=1.0, label="program T")
    ax.set_xlim(tau[z][0], tau[z][-1])
    ax.set_ylim(bottom=-0.02)
    ax.set_ylabel("T, N")
    ax.legend(fontsize=7)
    label(ax, "d", f"tensions, zoom {t_zoom - half:.0f}-{t_zoom + half:.0f} s (dt = 5 ms)")
    tau_axes(ax, w)
    ax = axs[1, 1]
    for k in range(3):
        ax.plot(tau[z], d["Ld"][z, k], color=COLORS[k], lw=0.6, label=f"$L'_{k + 1}$")
    ax.plot(prog.t_s * w, prog.ldot_mps[:, 0], "k--", lw=1.0, label="program l'")
    ax.set_xlim(tau[z][0], tau[z][-1])
    ax.set_ylabel("L', m/s")
    ax.legend(fontsize=7)
    label(ax, "e", "reel rates, zoom")
    tau_axes(ax, w)
    ax = axs[1, 2]
    for k in range(3):
        ax.plot(
            tau[z],
            (d["side"][z, k] - d["L"][z, k]) * 1e3,
            color=COLORS[k],
            lw=0.6,
            label=f"side$_{k + 1}$ - $L_{k + 1}$",
        )
    ax.set_xlim(tau[z][0], tau[z][-1])
    ax.set_ylabel("stretch, mm (< 0: slack)")
    ax.legend(fontsize=7)
    label(ax, "f", "tether stretch, zoom")
    tau_axes(ax, w)
    tq = q["t"][zq] * w
    ax = axs[2, 0]
    for k in range(3):
        ax.plot(tq, q["T"][zq, k], color=COLORS[k], lw=0.6, label=f"$T_{k + 1}$")
    ax.axhline(base.T_min_N, color="k", ls="--", lw=0.8, label="T_min (program floor)")
    ax.set_ylabel("T, N")
    ax.legend(fontsize=7)
    label(ax, "g", f"tensions, zoom {t_zoom - 0.2:.1f}-{t_zoom + 0.2:.1f} s (dt = 0.1 ms)")
    tau_axes(ax, w)
    ax = axs[2, 1]
    for k in range(3):
        ax.plot(tq, q["Ld"][zq, k], color=COLORS[k], lw=0.6, label=f"$L'_{k + 1}$")
    ax.plot(tq, q["ldnom"][zq, 0], "k--", lw=1.0, label="program l'")
    ax.set_ylabel("L', m/s")
    ax.legend(fontsize=7)
    label(ax, "h", "reel rates, fine zoom")
    tau_axes(ax, w)
    ax = axs[2, 2]
    for k in range(3):
        ax.plot(
            tq, (q["side"][zq, k] - q["L"][zq, k]) * 1e3, color=COLORS[k], lw=0.6, label=f"side$_{k + 1}$ - $L_{k + 1}$"
        )
    ax.axhline(0, color="k", lw=0.6)
    ax.set_ylabel("stretch, mm (< 0: slack)")
    ax.legend(fontsize=7)
    label(ax, "i", "tether stretch, fine zoom")
    tau_axes(ax, w)
    ax = axs[3, 0]
    for k in range(3):
        ax.plot(tau, d["w"][:, k, 2], color=COLORS[k], lw=0.5, label=rf"$\omega_{{z{k + 1}}}$")
    ax.set_ylabel("body rate z, 1/s")
    ax.legend(fontsize=7)
    label(ax, "j", "body rates (x, y stay 0), 0-100 s")
    tau_axes(ax, w)
    ax = axs[3, 1]
    ftau = f["t"] * w
    ax.plot(ftau, f["omega"], color="tab:red", lw=1.0, label="paper_table geocentric")
    ax.plot(prog.t_s * w, prog.thetadot_radps.mean(1) + w, "k--", lw=1.0, label="its program")
    rd = sim_arrays(ref_res)
    ax.plot(rd["t"] * w, rd["omega"], color="k", lw=0.8, alpha=0.6, label="'nominal' geocentric (T_min 0.2 N)")
    ax.set_ylabel("absolute formation spin, 1/s")
    ax.legend(fontsize=6, loc="upper right")
    label(ax, "k", "spin, whole run")
    spin_inset(ax, w)
    tau_axes(ax, w)
    ax = axs[3, 2]
    for k in range(3):
        ax.plot(ftau, f["L"][:, k] - f["lnom"][:, k], color=COLORS[k], lw=0.6, label=f"$L_{k + 1} - l_{{nom}}$")
    ax.set_ylabel("m")
    ax.legend(fontsize=7)
    label(ax, "l", "reel length error, whole run")
    tau_axes(ax, w)
    s = short.summary
    fig.suptitle(
        f"Stick-slip of 'paper_table' (T_min = {base.T_min_N} N): {s['reel_stops']} reel stops, "
        f"{s['slack_events_total']} slack switches in 0-100 s",
        fontsize=10,
    )
    save(fig, out / "mech_paper_table.png", "paper_table stick-slip mechanism")
    headline("paper_table", full, prog, ref_omega=ref_res.summary["omega_final"])
    print(
        f"  paper_table 0-100 s: reel stops={s['reel_stops']} restarts={s['reel_restarts']} "
        f"slack switches={s['slack_events_total']} rhs={s['rhs_evals']} wall={wall_short:.2f} s",
        flush=True,
    )
    ts = q["t"][zq]
    for k in range(3):
        Ld = q["Ld"][zq, k]
        resets = int(np.count_nonzero((Ld[:-1] > 0.3) & (Ld[1:] < 0.05)))
        err = q["L"][zq, k] - q["lnom"][zq, k]
        U = base.p_g_kgps2 * err + base.w_g_kgps * (Ld - q["ldnom"][zq, k])
        print(
            f"  paper_table {ts[0]:.1f}-{ts[-1]:.1f} s, tether {k + 1}: L' drops to 0 (stop) {resets} times "
            f"({resets / (ts[-1] - ts[0]):.0f}/s); min stretch on the 0.1 ms grid "
            f"{1e3 * (q['side'][zq, k] - q['L'][zq, k]).min():.3f} mm; L - l_nom = {err.mean():.1f} m, "
            f"reel force U (4.5) = {U.mean():.0f} N (T <= {q['T'][zq, k].max():.2f} N); "
            f"mean L' {Ld.mean():.2f} m/s vs program {q['ldnom'][zq, k].mean():.2f}",
            flush=True,
        )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="reports/figures")
    ap.add_argument("--n-out", type=int, default=4001, help="output grid of the 2000 s runs")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("nominal", "paper_table"):
        fig2(name, out)
    ref = fig4(args.n_out, out)
    fig56(args.n_out, out, ref)
    fig_mech(args.n_out, out, ref)


if __name__ == "__main__":
    main()
