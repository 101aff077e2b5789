#!/usr/bin/python3
"""PZ of the chain of N masses against an independent reference (numpy).

usage: /usr/bin/python3 tests/linear_chain_ref.py [N] [--mpsim PATH] [--keep DIR]

Writes the chain of bench/gen_chain.py (m = 1, k = 100, b = 0.5, a force F on the last mass,
the integrator x_N of its velocity) with a section `*PZ; INPUT F; OUTPUT xN; PZ;`, runs
`mpsim run FILE -o DIR`, reads DIR/STEM.1.pz.txt and compares

  - every pole with the eigenvalues of the 2N x 2N state matrix [[0, I], [-K, -B]] built here
    (K = k*T, B = b*T, T tridiagonal with 2 on the diagonal, 1 for the last mass, -1 beside it),
    plus the integrator's pole 0: each reference eigenvalue against the nearest reported pole not
    yet used, relative error |p - ref| / max(1, |ref|) <= 1e-9;
  - the transfer function x_N/I.F from the reported zeros, poles and gain (factored form) with
    the direct solve c (sI - A)^-1 b of the state-space model at ten frequencies: <= 1e-6
    relative (the force on the mass is -I.F);
  - the gain: -1 (x_N'' = -I.F / m at high frequency).

Prints the wall time of the mpsim run, the errors, and PASS or FAIL; exit status 0 when all pass.
Default N = 1000 (2001 poles). Needs Debian's python3-numpy.
"""
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def state_matrix(n, k=100.0, b=0.5):
    t = 2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    t[n - 1, n - 1] = 1
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -k * t
    a[n:, n:] = -b * t
    return a


def read_pz(path):
    """Poles, zeros, gain, and the poles listed as cancelled ('# cancelled OUT: pole RE IM zero RE IM')."""
    poles, zeros, gain, cancelled = [], [], None, []
    with open(path) as f:
        for line in f:
            w = line.split()
            if len(w) >= 5 and w[0] == '#' and w[1] == 'cancelled':
                k = w.index('pole')
                cancelled.append(complex(float(w[k + 1]), float(w[k + 2])))
                continue
            if not w or w[0].startswith('#'):
                continue
            if w[0] == 'pole':
                poles.append(complex(float(w[2]), float(w[3])))
            elif w[0] == 'zero':
                zeros.append(complex(float(w[2]), float(w[3])))
            elif w[0] == 'gain':
                gain = float(w[2])
    return np.array(poles), np.array(zeros), gain, np.array(cancelled)


def match(ref, got):
    """Each reference value against the nearest unused one of got: the largest relative error."""
    used = np.zeros(len(got), dtype=bool)
    worst = 0.0
    for r in ref[np.argsort(-np.abs(ref))]:
        d = np.abs(got - r)
        d[used] = np.inf
        i = int(np.argmin(d))
        used[i] = True
        worst = max(worst, d[i] / max(1.0, abs(r)))
    return worst


def main():
    args = sys.argv[1:]
    n = 1000
    mpsim = os.environ.get('MPSIM', os.path.join(ROOT, 'build', 'mpsim'))
    keep = None
    i = 0
    while i < len(args):
        if args[i] == '--mpsim':
            mpsim = args[i + 1]
            i += 2
        elif args[i] == '--keep':
            keep = args[i + 1]
            i += 2
        else:
            n = int(args[i])
            i += 1
    work = keep or tempfile.mkdtemp(prefix='chain_ref_')
    os.makedirs(work, exist_ok=True)
    dyn = os.path.join(work, f'chain_{n}.dyn')
    text = subprocess.run([sys.executable, os.path.join(ROOT, 'bench', 'gen_chain.py'), str(n)],
                          check=True, capture_output=True, text=True).stdout
    with open(dyn, 'w') as f:
        f.write(text)
        f.write(f'*PZ; :poles of the chain, zeros of x{n}/F :REC\nINPUT F; OUTPUT x{n};\nPZ;\n')
    t0 = time.time()
    r = subprocess.run([mpsim, 'run', dyn, '-o', work], capture_output=True, text=True)
    wall = time.time() - t0
    if r.returncode != 0:
        print(r.stderr)
        print(f'FAIL: mpsim exited with {r.returncode}')
        return 1
    poles, zeros, gain, cancelled = read_pz(os.path.join(work, f'chain_{n}.1.pz.txt'))
    a = state_matrix(n)
    ref = np.concatenate([np.linalg.eigvals(a), [0.0]])
    ok = True
    print(f'chain of {n} masses: mpsim run (parse, formulate, PZ, write) {wall:.2f} s wall')
    print(f'poles: {len(poles)} reported, {len(ref)} expected')
    ok &= len(poles) == len(ref)
    perr = match(ref, poles) if len(poles) == len(ref) else float('inf')
    print(f'poles: largest relative error {perr:.3g} (limit 1e-9)')
    ok &= perr <= 1e-9
    # x_N / I.F: the force on mass N is -I.F; state (x_1..x_N, v_1..v_N) and the integrator x_N
    bvec = np.zeros(2 * n)
    bvec[2 * n - 1] = -1.0  # the acceleration of mass N
    # the transfer function's poles: all of them but those cancelled with zeros
    keep = np.ones(len(poles), dtype=bool)
    for c in cancelled:
        d = np.abs(poles - c)
        d[~keep] = np.inf
        keep[int(np.argmin(d))] = False
    tf_poles = poles[keep]
    print(f'x{n}/F: {len(zeros)} zeros, {len(tf_poles)} poles after {len(cancelled)} cancellations')
    herr = 0.0
    for f in np.logspace(-2, 1, 10):
        s = 2j * np.pi * f
        v = np.linalg.solve(s * np.eye(2 * n) - a, bvec)
        h_direct = v[n - 1]  # x_N, the displacement of mass N (the integral of its velocity)
        h_fact = gain * np.exp(np.sum(np.log(s - zeros)) - np.sum(np.log(s - tf_poles)))
        herr = max(herr, abs(h_fact - h_direct) / abs(h_direct))
    print(f'x{n}/F from zeros, poles, gain vs direct solve: largest relative error {herr:.3g} (limit 1e-6)')
    ok &= herr <= 1e-6
    print(f'gain {gain!r} (expected -1)')
    ok &= gain is not None and abs(gain + 1) <= 1e-6
    print('PASS' if ok else 'FAIL')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
