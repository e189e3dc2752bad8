"""tether-mc from Python, in the style of a notebook: a case, one run, a small campaign, its verdict
and one plot.  Run it as ``python examples/quickstart.py [OUT_DIR]`` (default: a temporary folder);
the test suite runs it (tests/cli/test_examples.py), so it stays short: a campaign of 6 runs, which cannot
claim a 1 % failure rate (a real study flies hundreds: ``make dispersion``).  A case whose nominal program
does not deploy within its window (e.g. ``t_end_s = 300``: the sides reach L_d at t99 = 481 s) is
refused before the first run (:class:`mc.errors.NotDeployed`).
"""

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402

import mc  # noqa: E402

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="mc-quickstart-"))
out.mkdir(parents=True, exist_ok=True)

# %% A case: the built-in "nominal" deployment, shortened to 600 s (deployed at t99 = 481 s), 61 points.
case = mc.load_case("nominal").replace(t_end_s=600.0, n_out=61)
print(f"case {case.name}: masses {case.masses_kg} kg, design side L_d = {case.L_d_m} m")

# %% One run: summary scalars (units in mc.outputs) and time histories on the output grid.
res = mc.run_case(case)
print(
    f"one run: ok={res.ok}, final spin {res.summary.omega_final:.4f} 1/s, "
    f"peak tension {res.summary.tension_max_N:.3f} N"
)
hist = res.history_frame()

# %% A small campaign: the default dispersion spec around this shortened case, 6 runs.
spec = mc.load_spec("dispersions/default.toml", base=case)
camp = mc.run_campaign(spec, n=6, out_dir=out / "campaign", seed=1, progress="none")
print(f"campaign: {camp.n_done} runs, {camp.n_failed} crashed -> {camp.out_dir}")
data = mc.open_campaign(camp.out_dir)
print(data.summary[["run_id", "status", "omega_final", "tension_max_N"]].to_string(index=False))

# %% Its verdict against pipelines/requirements.toml (6 runs cannot show 1 % at 95 %: not a PASS).
verdict = mc.check(camp.out_dir, print_table=False)
print(f"verdict: {'PASS' if verdict.passed else 'not PASS'} (exit code {verdict.exit_code})")

# %% One plot: tether 1's length in the single run and in every campaign run.
fig, ax = plt.subplots(figsize=(6, 3.5))
h = data.histories(columns=["L_1"])
for _, g in h.groupby("run_id"):
    ax.plot(g["t"], g["L_1"], color="0.7", lw=0.8)
ax.plot(hist["t"], hist["L_1"], color="k", lw=1.5, label="one run (undispersed)")
ax.set_xlabel("t (s)")
ax.set_ylabel("tether 1 length L_1 (m)")
ax.legend()
fig.tight_layout()
fig.savefig(out / "L_1.png", dpi=100)
print(f"plot -> {out / 'L_1.png'}")
