#!/usr/bin/python3
"""AC analysis of the chain of N masses: mpsim against ngspice on the same system, same run.

usage: /usr/bin/python3 bench/chain_ac.py [N] [--per-decade P] [--mpsim PATH] [--ngspice PATH]
                                          [--keep DIR]

The mechanical chain of bench/gen_chain.py (m = 1, k = 100, b = 0.5; a force on the last mass)
gets the section

    *AC; INPUT F; OUTPUT A<N>, A1; AC 0.01 10 <3P+1>;

(P points per decade, default 10: the grid of ngspice's `.ac dec P 0.01 10`). Its electrical
analog for ngspice (velocity = voltage, force = current): C = 1 from each node to ground,
L = 1/k between neighbouring nodes (the first to ground), R = 1/b in parallel with each L, and a
1 A AC current source into the last node.

Reported per frequency point:
  mpsim    the AC table's solve time (the JSON summary's wall_time_s for the section, which
           covers assembling G + sC, the KLU refactorisation and solve, and the outputs) / points
  ngspice  its own "AC analysis time" (rusage) / points, and the part of it in its matrix work
           (AC load + factor + solve time)
and the wall time of each whole run (parse, set-up, analysis, output). The magnitudes |A<N>|
and |A1| of both are compared (relative difference; the sign convention of the source differs,
so phases are not). Default N = 100000. Needs /usr/bin/ngspice.
"""
import json
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def ngspice_netlist(n, per_decade, k=100.0, b=0.5):
    out = [f'* chain of {n} masses, electrical analog', f'I1 0 n{n} DC 0 AC 1']
    for i in range(1, n + 1):
        prev = '0' if i == 1 else f'n{i - 1}'
        out.append(f'C{i} n{i} 0 1')
        out.append(f'L{i} n{i} {prev} {1 / k:.17g}')
        out.append(f'R{i} n{i} {prev} {1 / b:.17g}')
    out += ['.control', f'ac dec {per_decade} 0.01 10', 'rusage all', 'set wr_singlescale', 'set wr_vecnames',
            'option numdgt=15', f'wrdata ngspice_ac.txt vm(n{n}) vm(n1)', '.endc', '.end']
    return '\n'.join(out) + '\n'


def read_mpsim_csv(path):
    rows = []
    with open(path) as f:
        header = f.readline()
        for line in f:
            if line.strip() and not line.startswith('#'):
                rows.append([float(x) for x in line.split(',')])
    return header, rows


def main():
    args = sys.argv[1:]
    n, per_decade, keep = 100000, 10, None
    mpsim = os.environ.get('MPSIM', os.path.join(ROOT, 'build', 'mpsim'))
    ngspice = 'ngspice'
    i = 0
    while i < len(args):
        a = args[i]
        if a in ('--per-decade', '--mpsim', '--ngspice', '--keep'):
            v = args[i + 1]
            i += 2
            if a == '--per-decade':
                per_decade = int(v)
            elif a == '--mpsim':
                mpsim = v
            elif a == '--ngspice':
                ngspice = v
            else:
                keep = v
        else:
            n = int(a)
            i += 1
    npts = 3 * per_decade + 1
    work = keep or tempfile.mkdtemp(prefix='chain_ac_')
    os.makedirs(work, exist_ok=True)

    # mpsim
    text = subprocess.run([sys.executable, os.path.join(HERE, 'gen_chain.py'), str(n)], check=True,
                          capture_output=True, text=True).stdout
    dyn = os.path.join(work, f'chain_{n}.dyn')
    with open(dyn, 'w') as f:
        f.write(text)
        f.write(f'*AC; :frequency response of the chain :REC\nINPUT F; OUTPUT A{n}, A1;\nAC 0.01 10 {npts};\n')
    t0 = time.time()
    r = subprocess.run([mpsim, 'run', dyn, '-o', work, '--quiet'], capture_output=True, text=True)
    m_wall = time.time() - t0
    if r.returncode != 0:
        sys.exit(f'mpsim failed ({r.returncode}): {r.stderr[-2000:]}')
    with open(os.path.join(work, f'chain_{n}.json')) as f:
        summary = json.load(f)
    ac = [t for t in summary['analyses'] if t['kind'] == 'ac'][0]
    m_solve = ac['statistics']['wall_time_s']
    _, mrows = read_mpsim_csv(os.path.join(work, f'chain_{n}.1.ac.csv'))

    # ngspice
    cir = os.path.join(work, f'chain_{n}.cir')
    with open(cir, 'w') as f:
        f.write(ngspice_netlist(n, per_decade))
    t0 = time.time()
    r = subprocess.run([ngspice, '-b', cir], capture_output=True, text=True, cwd=work)
    s_wall = time.time() - t0
    log = r.stdout + r.stderr
    m = re.search(r'AC analysis time\s*=\s*([0-9.eE+-]+)', log)
    # ngspice -b exits 1 after a .control block ("no simulations run" for the deck itself)
    if not m or not os.path.exists(os.path.join(work, 'ngspice_ac.txt')):
        sys.exit(f'ngspice failed ({r.returncode}): {log[-2000:]}')
    s_ac = float(m.group(1))
    with open(os.path.join(work, 'ngspice.log'), 'w') as f:
        f.write(log)

    def stat(name):
        g = re.search(name + r'\s*=\s*([0-9.eE+-]+)', log)
        return float(g.group(1)) if g else float('nan')

    s_lfs = stat('AC load time') + stat('AC factor time') + stat('AC solve time')
    srows = []
    with open(os.path.join(work, 'ngspice_ac.txt')) as f:
        f.readline()
        for line in f:
            w = line.split()
            if w:
                srows.append([float(x) for x in w])

    # the same grid, the same magnitudes
    worst = 0.0
    if len(srows) != len(mrows):
        print(f'warning: {len(mrows)} mpsim points, {len(srows)} ngspice points')
    for mr, sr in zip(mrows, srows):
        if abs(mr[0] - sr[0]) > 1e-9 * mr[0]:
            print(f'warning: grids differ at {mr[0]} / {sr[0]} Hz')
        for a, b in ((mr[1], sr[1]), (mr[4], sr[2])):
            if b > 1e-200:  # far masses at high frequency underflow in both
                worst = max(worst, abs(a - b) / b)

    print(f'chain of {n} masses, AC 0.01..10 Hz, {npts} points ({per_decade} per decade)')
    print(f'  mpsim   {1e3 * m_solve / npts:8.2f} ms per point   (AC section {m_solve:.3f} s; whole run {m_wall:.2f} s)')
    print(f'  ngspice {1e3 * s_ac / npts:8.2f} ms per point   (AC analysis {s_ac:.3f} s; whole run {s_wall:.2f} s)')
    print(f'          {1e3 * s_lfs / npts:8.2f} ms per point   of it in ngspice\'s AC load + factor + solve')
    print(f'  |A{n}|, |A1|: largest relative difference mpsim vs ngspice {worst:.3g}')
    if not keep:
        for name in os.listdir(work):
            os.unlink(os.path.join(work, name))
        os.rmdir(work)
    return 0


if __name__ == '__main__':
    sys.exit(main())
