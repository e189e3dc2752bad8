"""Synthetic campaigns at several sizes (``bench_campaign.py --synthetic 5000,20000,100000``): the cost of
the bookkeeping, the histories and their parts with no simulation, and a resume after SIGKILL.

For each N a fresh interpreter writes an N-run synthetic campaign with tests/helpers/fake_campaign.py
(1116 time points, LHS, chunks of --chunk-size, in-process, as bench_report.py makes its campaign) and
prints its wall and process CPU time, its peak RSS, the dataset's KB per run and the manifest's size.
Per run figures that stay flat from N to N are the linear costs the issue asks for.

``--kill-at F`` then writes the largest N again into a second folder, SIGKILLs the writer once F of its
chunks have their completion record, resumes it (``resume=True``: the kept chunks are verified by their
checksums, the others written) and checks that the result equals the uninterrupted campaign: every
run_id once, the summaries equal (pandas, the nondeterministic columns aside) and every part's sha256
equal.  ``--report N,...`` also times ``mc report`` on those sizes (a child per report, its peak RSS).
Each campaign is deleted once measured unless ``--keep`` names a folder.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
N_T = 1116


def child(out: str, n: int, chunk: int, resume: bool) -> None:
    """In a fresh interpreter: write (or resume) the synthetic campaign; print its costs as JSON."""
    sys.path.insert(0, str(ROOT))
    from tests.helpers.fake_campaign import make_fake_campaign

    t0, c0 = time.perf_counter(), time.process_time()
    make_fake_campaign(
        Path(out),
        n,
        n_t=N_T,
        chunk_size=chunk,
        design="lhs",
        violate={"failed": [7], "spin": [5]},
        resume=resume,
    )
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print("RESULT " + json.dumps({"wall": wall, "cpu": cpu, "rss_mib": rss}), flush=True)


def _cmd(out: Path, n: int, chunk: int, resume: bool) -> list[str]:
    return [sys.executable, __file__, "--child", str(out), str(n), str(chunk), "1" if resume else "0"]


def _env() -> dict:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def write(out: Path, n: int, chunk: int, resume: bool = False) -> dict:
    """Costs of one campaign written (or resumed) by a child interpreter."""
    p = subprocess.run(_cmd(out, n, chunk, resume), env=_env(), capture_output=True, text=True)
    line = [x for x in p.stdout.splitlines() if x.startswith("RESULT ")]
    if p.returncode or not line:
        raise SystemExit(f"writer failed (exit {p.returncode}): {p.stderr.strip()[-500:]}")
    r = json.loads(line[0][7:])
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    r.update(kb_per_run=size / n / 1e3, manifest_kb=(out / "manifest.json").stat().st_size / 1e3)
    return r


def killed_and_resumed(out: Path, n: int, chunk: int, frac: float) -> dict:
    """Write into ``out``, SIGKILL the writer once ``frac`` of the chunks are recorded, resume."""
    n_chunks = -(-n // chunk)
    p = subprocess.Popen(_cmd(out, n, chunk, False), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    rec = out / "chunks"
    while p.poll() is None:
        done = len(list(rec.glob("chunk-*.json"))) if rec.is_dir() else 0
        if done >= frac * n_chunks:
            p.send_signal(signal.SIGKILL)
            break
        time.sleep(0.2)
    p.wait()
    done = len(list(rec.glob("chunk-*.json")))
    r = write(out, n, chunk, resume=True)
    r.update(killed_after_chunks=done, n_chunks=n_chunks, exit=p.returncode)
    return r


def same_campaign(a: Path, b: Path) -> str:
    """'identical ...' when the two campaigns hold the same runs, or the first difference."""
    import pandas as pd

    sys.path.insert(0, str(ROOT))
    from mc.campaign.dataset_store import load_chunk_records
    from mc.campaign.types import NONDETERMINISTIC_COLUMNS

    ra, rb = load_chunk_records(a), load_chunk_records(b)
    if sorted(ra) != sorted(rb):
        return f"chunks differ: {len(ra)} vs {len(rb)}"
    for k in sorted(ra):
        for part in ("summary", "history"):
            if (ra[k].get(part) or {}).get("sha256") != (rb[k].get(part) or {}).get("sha256"):
                if part == "history":
                    return f"chunk {k}: history part differs"
    sa = pd.concat([pd.read_parquet(a / ra[k]["summary"]["file"]) for k in sorted(ra)], ignore_index=True)
    sb = pd.concat([pd.read_parquet(b / rb[k]["summary"]["file"]) for k in sorted(rb)], ignore_index=True)
    if sorted(sa["run_id"]) != list(range(len(sa))):
        return "run ids are not 0..N-1 once each"
    drop = [c for c in NONDETERMINISTIC_COLUMNS if c in sa]
    pd.testing.assert_frame_equal(sa.drop(columns=drop), sb.drop(columns=drop))
    return f"identical: {len(sa)} runs once each, summaries equal, {len(ra)} history parts of equal sha256"


def report(camp: Path, out: Path) -> dict:
    """Wall time and peak RSS of one ``mc report`` child."""
    cmd = [
        sys.executable,
        "-m",
        "mc",
        "report",
        str(camp),
        "--out",
        str(out),
        "--nominal",
        str(camp / "nominal.parquet"),
    ]
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    err = p.stderr.read().decode(errors="replace").strip().splitlines() if p.stderr else []
    phases = next((x for x in reversed(err) if " wrote " in x), "")
    return dict(
        wall=time.perf_counter() - t0, rss_mib=ru.ru_maxrss / 1024, exit=os.waitstatus_to_exitcode(status), log=phases
    )


def run(sizes: list[int], chunk: int, kill_at: float | None, keep: str | None, reports: set) -> int:
    base = Path(keep) if keep else Path(os.environ.get("TMPDIR", "/tmp")) / f"mc-synthetic-{os.getpid()}"
    base.mkdir(parents=True, exist_ok=True)
    print(f"synthetic campaigns: {N_T} time points, LHS, chunks of {chunk}; in {base}; {os.cpu_count()} CPUs")
    print(f"{'N':>8} {'wall s':>8} {'CPU s':>8} {'CPU ms/run':>11} {'RSS MiB':>8} {'KB/run':>7} {'manifest KB':>12}")
    rc = 0
    for i, n in enumerate(sizes):
        out = base / f"n{n}"
        shutil.rmtree(out, ignore_errors=True)
        r = write(out, n, chunk)
        print(
            f"{n:>8} {r['wall']:>8.1f} {r['cpu']:>8.1f} {r['cpu'] / n * 1e3:>11.3f} {r['rss_mib']:>8.0f} "
            f"{r['kb_per_run']:>7.1f} {r['manifest_kb']:>12.1f}   (load {os.getloadavg()[0]:.1f})",
            flush=True,
        )
        if n in reports:
            rp = report(out, base / f"report-{n}")
            print(f"         mc report: exit {rp['exit']}, wall {rp['wall']:.1f} s, peak RSS {rp['rss_mib']:.0f} MiB")
            print(f"         {rp['log']}", flush=True)
            rc = max(rc, rp["exit"] if rp["exit"] != 1 else 0)
        if kill_at is not None and i == len(sizes) - 1:
            k_out = base / f"n{n}-killed"
            shutil.rmtree(k_out, ignore_errors=True)
            k = killed_and_resumed(k_out, n, chunk, kill_at)
            print(
                f"SIGKILL at {k['killed_after_chunks']}/{k['n_chunks']} chunks recorded (exit {k['exit']}); "
                f"resume: wall {k['wall']:.1f} s, CPU {k['cpu']:.1f} s, peak RSS {k['rss_mib']:.0f} MiB"
            )
            verdict = same_campaign(out, k_out)
            print(f"resumed vs uninterrupted: {verdict}", flush=True)
            rc = max(rc, 0 if verdict.startswith("identical") else 1)
            if not keep:
                shutil.rmtree(k_out, ignore_errors=True)
        if not keep:
            shutil.rmtree(out, ignore_errors=True)
            shutil.rmtree(base / f"report-{n}", ignore_errors=True)
    if not keep:
        shutil.rmtree(base, ignore_errors=True)
    return rc


if __name__ == "__main__" and sys.argv[1:2] == ["--child"]:
    child(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5] == "1")
