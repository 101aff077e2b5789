#!/usr/bin/python3
"""bench/chain.py — the chain benchmark: mpsim against the exact solution and against ngspice.

Run it with /usr/bin/python3 (Debian's python3-numpy and python3-scipy); a python3 earlier on
PATH (a virtualenv, a conda base) may lack them. It installs nothing; .ci/run does not run it.

    /usr/bin/python3 bench/chain.py [--sizes 10,100,1000,10000,100000] [--mpsim build/mpsim]
                                    [--ngspice ngspice] [--target 1e-4] [--keep DIR]

The model: N masses in a line (m = 1 kg each), mass i tied to mass i-1 (mass 1 to the frame) by a
spring (k = 100 N/m) and a damper (b = 0.5 N.s/m) in parallel; a 1 N force pulls the last mass
from t = 0; zero initial state; 0..10 s. Outputs: the velocities of the last mass (A_N) and of the
middle mass (A_{N//2}) and the position of the last mass (x_N, an integrator block).

For each N the script
  1. writes chain_N.dyn (the mpsim problem, written as a user would: *TR; TR 0 10; PRINT(1000) ...)
     and chain_N.cir (the ngspice netlist of the electrical analog: velocity = node voltage,
     mass = C to ground, compliance 1/k = L, damping b = R = 1/b, force = current source, x_N =
     a VCCS charging a 1 F capacitor);
  2. computes the exact solution of the outputs: M = m I, K = k T, B = b T with T the tridiagonal
     fixed-free matrix, whose eigenpairs are known in closed form, so every mode is a damped
     oscillator with a closed-form step response (cross-checked against a dense eigendecomposition
     of the 2N first-order system for N <= 100);
  3. runs mpsim at its default tolerances and then at rtol 10x tighter each time until the max
     abs error over the outputs and the 1001 PRINT points is <= --target; when the default already
     meets the target, also at rtol 10x looser each time while it still does; the comparison row
     is the loosest rtol that meets the target;
  4. runs ngspice (.tran TSTEP 10 0 TMAX uic, TSTEP = TMAX, method trap by default) along two
     ladders until its max abs error, over the same outputs at ngspice's own time points (no
     interpolation, which favours ngspice), is <= the error mpsim reached in its comparison row:
     TMAX halved from 0.01 s at ngspice's default reltol 1e-3, and reltol 1e-4, 1e-5, ... at
     TMAX 0.01 s; the comparison uses the fastest run (CPU time) of either ladder that reaches
     the error (at N <= 100 the TMAX ladder tends to win, at N >= 1000 the reltol one). A ladder
     stops at a run slower than the best so far or longer than --ng-timeout (120 s; the tables
     say so);
  5. prints Markdown tables and writes them to bench/results.md (or --results FILE).

Wall times are those of whole processes (time.perf_counter around the subprocess: start-up,
parsing, analysis, writing the results), for both tools; a run shorter than 2 s is repeated
(--repeat, 5) and the fastest kept. mpsim's own analysis time (wall_time_s of its JSON) is shown
as well, and "ms/step" divides it by the accepted steps.
"""
import argparse
import datetime
import hashlib
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time

try:
    import numpy as np
except ImportError:  # pragma: no cover
    sys.exit("chain.py needs numpy and scipy: run it with /usr/bin/python3 "
             "(apt-get install python3-numpy python3-scipy)")

M, K, B, F0, T_END, NPRINT = 1.0, 100.0, 0.5, 1.0, 10.0, 1000
HERE = os.path.dirname(os.path.abspath(__file__))


def mid_of(n):
    return max(1, n // 2)


# ---- problem files ---------------------------------------------------------------------------

def write_dyn(n, path):
    """The mpsim problem; the system part is line for line what bench/gen_chain.py writes."""
    mid = mid_of(n)
    with open(path, "w") as f:
        f.write(f"*: chain of {n} masses\n*SYSTEM;\n")
        f.write("m = 1; ::[kg] mass of each body\nk = 100; ::[N/m] stiffness of each spring\n")
        f.write("b = 0.5; ::[N.s/m] damping of each damper\nF0 = 1; ::[N] step force on the last body\n")
        prev = "0"
        for i in range(1, n + 1):
            node = f"A{i}"
            poles = f"{node}-{prev}" if prev != "0" else node
            f.write(f"m{i} > C {node} = m;\nk{i} > L {poles} = 1/k;\nb{i} > G {poles} = b;\n")
            prev = node
        # J A = -F0 pulls A away from the reference: +F0 in the +x direction
        f.write(f"F > J {prev} = -F0;\n")
        f.write(f"BI > @Int {prev}, x{n}; ::[m] position of the last body\n")
        f.write(f"*TR; TR 0 {T_END:g};\nPRINT({NPRINT}) A{n}, A{mid}, x{n};\n")
    return [f"A{n}", f"A{mid}", f"x{n}"]


def write_cir(n, path, tmax, opts):
    """The electrical analog for ngspice; wrdata writes every computed time point."""
    mid = mid_of(n)
    lines = [f"chain of {n} masses, electrical analog"]
    for i in range(1, n + 1):
        a, p = f"a{i}", (f"a{i-1}" if i > 1 else "0")
        lines.append(f"C{i} {a} 0 {M:g}")
        lines.append(f"L{i} {a} {p} {1/K:g}")
        lines.append(f"R{i} {a} {p} {1/B:g}")
    # a current source from 0 to aN injects F0 into aN: positive velocity, as in mpsim
    lines.append(f"IF 0 a{n} DC {F0:g}")
    lines.append(f"GX 0 xn a{n} 0 1")  # dx/dt = v(aN): 1 A/V into a 1 F capacitor
    lines.append("CX xn 0 1")
    lines.append(f".options {opts}")
    lines.append(f".tran {tmax:.6g} {T_END:g} 0 {tmax:.6g} uic")
    lines += [".control", "set wr_singlescale", "set wr_vecnames", "option numdgt=15", "run",
              f"wrdata {os.path.basename(path)[:-4]}.txt v(a{n}) v(a{mid}) v(xn)", "quit", ".endc", ".end"]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


# ---- the exact solution ----------------------------------------------------------------------

def exact_modal(n, t, chunk=None):
    """v_N, v_mid and x_N at the times t from the closed-form modes of the fixed-free chain.

    T = tridiag(-1, 2, -1) with T[N-1, N-1] = 1 has theta_j = (2j-1) pi / (2N+1), lambda_j =
    4 sin^2(theta_j / 2), phi_j(i) = sin(i theta_j), |phi_j|^2 = (2N+1)/4. Mode j: c'' + 2 s c' +
    w^2 c = g with w^2 = k lambda / m, 2 s = b lambda / m, g = F0 phi_j(N) / (m |phi_j|^2);
    from rest: c' = g/wd e^{-st} sin(wd t), c = g/w^2 (1 - e^{-st}(cos wd t + s/wd sin wd t)).
    """
    t = np.asarray(t, dtype=float)
    mid = mid_of(n)
    j = np.arange(1, n + 1, dtype=float)
    theta = (2 * j - 1) * np.pi / (2 * n + 1)
    lam = 4 * np.sin(theta / 2) ** 2
    w2 = K * lam / M
    s = B * lam / (2 * M)
    wd = np.sqrt(w2 - s * s)
    g = F0 * np.sin(n * theta) / (M * (2 * n + 1) / 4)
    cv_n = np.sin(n * theta) * g / wd
    cv_m = np.sin(mid * theta) * g / wd
    cx = np.sin(n * theta) * g / w2
    out = np.zeros((3, t.size))
    chunk = chunk or max(1, int(4e6 // max(1, t.size)))
    for a in range(0, n, chunk):
        sl = slice(a, min(n, a + chunk))
        st = np.outer(s[sl], t)
        ph = np.outer(wd[sl], t)
        e = np.exp(-st)
        sn = np.sin(ph)
        es = e * sn
        out[0] += cv_n[sl] @ es
        out[1] += cv_m[sl] @ es
        # 1 - e(cos + s/wd sin) written without cancellation of large terms
        q = -np.expm1(-st) + e * (2 * np.sin(ph / 2) ** 2) - (s[sl] / wd[sl])[:, None] * es
        out[2] += cx[sl] @ q
    return out


def exact_dense(n, t):
    """The same outputs from a dense eigendecomposition of z' = A z + f, z = [x; v] (N <= ~1000)."""
    import scipy.linalg as sla
    T = 2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    T[n - 1, n - 1] = 1
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -K / M * T
    A[n:, n:] = -B / M * T
    f = np.zeros(2 * n)
    f[2 * n - 1] = F0 / M
    mu, V = sla.eig(A)
    c = np.linalg.solve(V, f.astype(complex))
    mid = mid_of(n)
    rows = [n + n - 1, n + mid - 1, n - 1]  # v_N, v_mid, x_N
    # z(t) = V diag((e^{mu t} - 1)/mu) c
    E = np.expm1(np.outer(mu, t)) / mu[:, None]
    return np.real(V[rows, :] @ (c[:, None] * E))


# ---- running the tools -----------------------------------------------------------------------

def timed(cmd, cwd, repeat, timeout=None):
    """Runs cmd; returns (best wall time, best CPU time, CompletedProcess of the last run).

    CPU time is user + system of the child (getrusage of the waited-for children before and after;
    the benchmark runs one child at a time): on a loaded machine it varies much less than wall.
    Runs shorter than 2 s are repeated up to `repeat` times."""
    best, best_cpu, proc = math.inf, math.inf, None
    for r in range(max(1, repeat)):
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              timeout=timeout)
        dt = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        best, best_cpu = min(best, dt), min(best_cpu, cpu)
        if proc.returncode != 0 or dt > 2.0:
            break
    return best, best_cpu, proc


def run_mpsim(mpsim, n, d, rtol, repeat, cols):
    stem = f"chain_{n}"
    out = os.path.join(d, f"mpsim_rtol_{rtol:g}" if rtol else "mpsim_default")
    os.makedirs(out, exist_ok=True)
    cmd = [mpsim, "run", f"{stem}.dyn", "-o", out, "--quiet"]
    if rtol:
        cmd += ["--rtol", f"{rtol:g}"]
    wall, cpu, stats = math.inf, math.inf, None
    for r in range(max(1, repeat)):  # the fastest of `repeat` runs, for each of the times
        w, c, proc = timed(cmd, d, 1)
        if proc.returncode != 0:
            raise RuntimeError(f"mpsim failed ({proc.returncode}): {proc.stderr.decode()[-2000:]}")
        with open(os.path.join(out, f"{stem}.json")) as f:
            st = json.load(f)["analyses"][0]["statistics"]
        wall, cpu = min(wall, w), min(cpu, c)
        if stats is None or st["wall_time_s"] < stats["wall_time_s"]:
            stats = st
        if w > 2.0:
            break
    csv = os.path.join(out, f"{stem}.1.tr.csv")
    with open(csv) as f:
        header = [h.split(" [")[0] for h in f.readline().strip().split(",")]
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    idx = [header.index(c) for c in cols]
    return wall, cpu, stats, data[:, 0], data[:, idx].T


def run_ngspice(ngspice, n, d, tmax, opts, repeat, timeout):
    stem = f"chain_{n}"
    cir = os.path.join(d, f"{stem}.cir")
    write_cir(n, cir, tmax, opts)
    txt = os.path.join(d, f"{stem}.txt")
    if os.path.exists(txt):
        os.remove(txt)
    wall, cpu, proc = timed([ngspice, "-b", f"{stem}.cir"], d, repeat, timeout)
    if proc.returncode != 0 or not os.path.exists(txt):
        raise RuntimeError(f"ngspice failed ({proc.returncode}): {proc.stderr.decode()[-2000:]}")
    data = np.loadtxt(txt, skiprows=1)
    return wall, cpu, data[:, 0], data[:, 1:4].T


# ---- the benchmark ---------------------------------------------------------------------------

def bench_one(n, a, d, log):
    load = os.getloadavg()[0]
    cols = write_dyn(n, os.path.join(d, f"chain_{n}.dyn"))
    tg = np.linspace(0, T_END, NPRINT + 1)
    ref_grid = exact_modal(n, tg)
    if n <= 100:
        dense = exact_dense(n, tg)
        dev = np.max(np.abs(dense - ref_grid))
        log(f"N={n}: modal vs dense eigendecomposition: max difference {dev:.2e}")
        if dev > 1e-9:
            raise RuntimeError(f"N={n}: the two exact solutions disagree by {dev:g}")

    def mp(rtol):
        wall, cpu, st, t, y = run_mpsim(a.mpsim, n, d, rtol, a.repeat, cols)
        if len(t) != NPRINT + 1 or np.max(np.abs(t - tg)) > 1e-9:
            raise RuntimeError("mpsim's PRINT grid is not the expected one")
        errs = np.max(np.abs(y - ref_grid), axis=1)
        row = dict(rtol=rtol or 1e-6, default=rtol is None, wall=wall, cpu=cpu, steps=st["steps"],
                   rejected=st["rejected_steps"], newton=st["newton_iterations"],
                   lu=st["lu_factorisations"], analysis=st["wall_time_s"], err=float(errs.max()),
                   errs=[float(e) for e in errs])
        row["ms_step"] = 1e3 * row["analysis"] / max(1, row["steps"])
        log(f"N={n}: mpsim rtol {row['rtol']:g}{' (default)' if row['default'] else ''}: "
            f"{row['steps']} steps, {row['newton']} Newton, {row['lu']} LU, wall {wall:.3f} s, cpu {cpu:.3f} s "
            f"(analysis {row['analysis']:.3f} s), max error {row['err']:.2e} "
            f"(vN {errs[0]:.1e}, vmid {errs[1]:.1e}, xN {errs[2]:.1e})")
        return row

    runs = [mp(None)]
    if runs[0]["err"] <= a.target:
        rtol = 1e-5
        while rtol <= 1e-2:
            r = mp(rtol)
            runs.append(r)
            if r["err"] > a.target:
                break
            rtol *= 10
    else:
        rtol = 1e-7
        while runs[-1]["err"] > a.target and rtol >= 1e-12:
            runs.append(mp(rtol))
            rtol /= 10
    ok = [r for r in runs if r["err"] <= a.target]
    chosen = max(ok, key=lambda r: r["rtol"]) if ok else min(runs, key=lambda r: r["err"])

    ng = []
    ng_note = ""
    if a.ngspice and n <= a.ng_max_n:
        goal = chosen["err"]
        best = math.inf  # CPU time of the fastest run so far that reached the goal
        # two ladders, each cheap to dear: TMAX halved at ngspice's default reltol, and reltol
        # divided by 10 at TMAX = the PRINT interval; a ladder stops at the goal, at a run slower
        # than the best run so far (later ones are slower still), or at a run over the timeout
        ladders = [[(1e-3, T_END / NPRINT / 2 ** i) for i in range(a.ng_halvings + 1)],
                   [(10.0 ** -e, T_END / NPRINT) for e in range(4, 11)]]
        for ladder in ladders:
            if ng and not ng[0]["points"]:
                ng_note += "; the cheapest run timed out, so the other ladder was not tried"
                break
            for reltol, tmax in ladder:
                opts = f"method={a.ng_method} reltol={reltol:g}"
                try:
                    wall, cpu, t, y = run_ngspice(a.ngspice, n, d, tmax, opts, a.repeat, a.ng_timeout)
                except subprocess.TimeoutExpired:
                    ng_note = f"a run ({opts}, TMAX {tmax:.3g} s) exceeded {a.ng_timeout:g} s"
                    log(f"N={n}: ngspice {opts} TMAX {tmax:.3g}: > {a.ng_timeout:g} s, ladder stopped")
                    ng.append(dict(opts=opts, tmax=tmax, wall=math.inf, cpu=math.inf, points=0, err=math.inf))
                    break
                errs = np.max(np.abs(y - exact_modal(n, t)), axis=1)
                r = dict(opts=opts, tmax=tmax, wall=wall, cpu=cpu, points=len(t), err=float(errs.max()))
                ng.append(r)
                log(f"N={n}: ngspice {opts} TMAX {tmax:.3g}: {len(t)} points, wall {wall:.3f} s, cpu {cpu:.3f} s, max error "
                    f"{r['err']:.2e} (vN {errs[0]:.1e}, vmid {errs[1]:.1e}, xN {errs[2]:.1e})")
                if r["err"] <= goal:
                    best = min(best, cpu)
                    break
                if cpu > best:
                    break
    elif a.ngspice:
        ng_note = f"not run (N > --ng-max-n {a.ng_max_n})"
    else:
        ng_note = "not run (--ngspice '')"
    return dict(n=n, load=load, mpsim=runs, chosen=chosen, ngspice=ng, ng_note=ng_note)


def fmt_t(s):
    return f"{s:.3g}" if s >= 0.01 else f"{s:.2g}"


def ng_best(R):
    """ngspice's fastest run (CPU time) whose error is at most mpsim's in its comparison row."""
    ok = [r for r in R["ngspice"] if r["err"] <= R["chosen"]["err"]]
    return min(ok, key=lambda r: r["cpu"]) if ok else None


def tables(results, a):
    out = []
    out.append(f"### Summary (target max error {a.target:g})\n")
    out.append("mpsim: the loosest rtol that meets the target; ngspice: its fastest run (CPU time) whose max "
               "error is at most mpsim's. Times are whole processes; \"analysis\" is mpsim's own transient "
               "time (JSON wall_time_s) and ms/step divides it by the steps; load is the 1-minute load "
               f"average when the N started ({os.cpu_count()} CPUs).\n")
    out.append("| N | load | mpsim rtol | steps | Newton it. | LU | mpsim wall [s] | mpsim CPU [s] | analysis [s] "
               "| ms/step | mpsim max error | ngspice settings | ngspice points | ngspice wall [s] "
               "| ngspice CPU [s] | ngspice max error | wall ratio ngspice/mpsim | CPU ratio ngspice/mpsim |")
    out.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    for R in results:
        c, g = R["chosen"], ng_best(R)
        if g:
            ng = (f"{g['opts']}, TMAX {g['tmax']:.3g} | {g['points']} | {fmt_t(g['wall'])} | {fmt_t(g['cpu'])} | "
                  f"{g['err']:.2e} | {g['wall'] / c['wall']:.1f} | {g['cpu'] / c['cpu']:.1f}")
        else:
            done = [r for r in R["ngspice"] if r["points"]]
            best = min(done, key=lambda r: r["err"]) if done else None
            why = R["ng_note"] or "not reached"
            ng = (f"not reached: best {best['err']:.2e} ({best['opts']}, TMAX {best['tmax']:.3g}, "
                  f"{fmt_t(best['wall'])} s); {why} | — | — | — | — | — | —" if best
                  else f"{why} | — | — | — | — | — | —")
        cmark = "" if c["err"] <= a.target else " (target not met)"
        out.append(f"| {R['n']} | {R['load']:.1f} | {c['rtol']:g}{' (default)' if c['default'] else ''}{cmark} | "
                   f"{c['steps']} | "
                   f"{c['newton']} | {c['lu']} | {fmt_t(c['wall'])} | {fmt_t(c['cpu'])} | {fmt_t(c['analysis'])} | "
                   f"{c['ms_step']:.3g} | {c['err']:.2e} | {ng} |")
    out.append("\n### Every mpsim run\n")
    out.append("| N | rtol | steps | rejected | Newton it. | LU | wall [s] | CPU [s] | analysis [s] | ms/step "
               "| error v_N | error v_mid | error x_N |")
    out.append("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for R in results:
        for r in R["mpsim"]:
            e = r["errs"]
            out.append(f"| {R['n']} | {r['rtol']:g}{' (default)' if r['default'] else ''} | {r['steps']} | "
                       f"{r['rejected']} | {r['newton']} | {r['lu']} | {fmt_t(r['wall'])} | {fmt_t(r['cpu'])} | "
                       f"{fmt_t(r['analysis'])} | {r['ms_step']:.3g} | {e[0]:.1e} | {e[1]:.1e} | {e[2]:.1e} |")
    out.append("\n### Every ngspice run (TSTEP = TMAX; error at ngspice's own time points)\n")
    out.append("| N | .options | TMAX [s] | time points | wall [s] | CPU [s] | max error |")
    out.append("|---:|---|---:|---:|---:|---:|---:|")
    for R in results:
        for r in R["ngspice"]:
            if r["points"]:
                out.append(f"| {R['n']} | {r['opts']} | {r['tmax']:.3g} | {r['points']} | {fmt_t(r['wall'])} | "
                           f"{fmt_t(r['cpu'])} | {r['err']:.2e} |")
            else:
                out.append(f"| {R['n']} | {r['opts']} | {r['tmax']:.3g} | — | > {a.ng_timeout:g} (stopped) | — | — |")
        if R["ng_note"] and not any(not r["points"] for r in R["ngspice"]):
            out.append(f"| {R['n']} | {R['ng_note']} | | | | | |")
    return "\n".join(out) + "\n"


def machine():
    model = "?"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{os.cpu_count()} CPUs (nproc), {model}; load average at start {os.getloadavg()[0]:.2f}"


def version_of(cmd):
    try:
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=30)
        return p.stdout.decode(errors="replace").strip()
    except (OSError, subprocess.SubprocessError):
        return "?"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="10,100,1000,10000,100000", help="chain lengths N (comma-separated)")
    ap.add_argument("--mpsim", default=os.path.join(HERE, "..", "build", "mpsim"))
    ap.add_argument("--ngspice", default="ngspice", help="ngspice command; '' skips ngspice")
    ap.add_argument("--target", type=float, default=1e-4, help="max abs error mpsim must reach")
    ap.add_argument("--keep", metavar="DIR", help="write the problem files and results here and keep them")
    ap.add_argument("--repeat", type=int, default=5, help="runs shorter than 2 s: best of this many")
    ap.add_argument("--ng-method", default="trap", help="ngspice integration method (trap or gear)")
    ap.add_argument("--ng-timeout", type=float, default=120, help="seconds; a longer ngspice run ends its sweep")
    ap.add_argument("--ng-max-n", type=int, default=10**9, help="run ngspice only up to this N")
    ap.add_argument("--ng-halvings", type=int, default=8, help="how many times the TMAX ladder halves TMAX")
    ap.add_argument("--results", default=os.path.join(HERE, "results.md"), help="Markdown output file")
    a = ap.parse_args()
    sizes = [int(s.replace("_", "")) for s in a.sizes.split(",") if s.strip()]

    if a.ngspice and not shutil.which(a.ngspice):
        sys.exit(f"chain.py: ngspice not found ({a.ngspice}); apt-get install ngspice, or --ngspice ''")
    base = a.keep or tempfile.mkdtemp(prefix="mpsim-chain-")
    os.makedirs(base, exist_ok=True)
    # a private copy: the build tree may be rebuilt while the benchmark runs
    src = os.path.abspath(a.mpsim)
    with open(src, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()[:12]
    a.mpsim = os.path.join(base, "mpsim")
    shutil.copy2(src, a.mpsim)
    rev = version_of(["git", "-C", os.path.dirname(src), "describe", "--always", "--dirty"])
    head = ["# Chain benchmark results\n",
            f"- date: {datetime.datetime.now().isoformat(timespec='seconds')}",
            f"- machine: {machine()}",
            f"- mpsim: {src} (sha256 {digest}, tree {rev}), {version_of([a.mpsim, '--version'])}",
            f"- ngspice: {version_of(['sh', '-c', a.ngspice + ' --version | grep -m1 ngspice']) if a.ngspice else 'not run'}",
            f"- command: {' '.join(sys.argv)}", ""]
    log = lambda s: print(s, file=sys.stderr, flush=True)
    results = []
    try:
        for n in sizes:
            d = os.path.join(base, f"N{n}")
            os.makedirs(d, exist_ok=True)
            results.append(bench_one(n, a, d, log))
            text = "\n".join(head) + "\n" + tables(results, a)
            with open(a.results, "w") as f:
                f.write(text)
            with open(os.path.join(base, "results.json"), "w") as f:
                json.dump(results, f, indent=1)
    finally:
        if not a.keep:
            shutil.rmtree(base, ignore_errors=True)
    print(text)


if __name__ == "__main__":
    main()
