#!/usr/bin/python3
"""Reference for ev_relay_oscillator (closed form, Python standard library only).
Model: x'' = -sgn(x), x(0) = A > 0, x'(0) = 0 (two integrators BI1 v = -sgn(x), BI2 x = v).
With s = sqrt(2 A) (the time to fall from A to 0 under the unit acceleration) the period is 4 s and, for tau = t mod 4s,
  0  <= tau <= s  : x = A - tau^2/2,                v = -tau,         u = -sgn(x) = -1
  s  <= tau <= 3s : x = -s (tau - s) + (tau - s)^2/2, v = -s + (tau - s), u = +1
  3s <= tau <= 4s : x = s (tau - 3s) - (tau - 3s)^2/2, v = s - (tau - 3s), u = -1
The energy v^2/2 + |x| = A is constant; x crosses 0 at t = s, 3s, 5s, ... with speed s."""
# --- check-file mode: "python3 THIS.ref.py --check" prints THIS.check from the numbers computed here ---
import sys as _sys, io as _io
CHECK = '--check' in _sys.argv
if CHECK:
    _sys.argv.remove('--check'); _stdout = _sys.stdout; _sys.stdout = _io.StringIO()
_lines = []
def _g(v):
    s = '%.10g' % float(v)
    return '0' if s in ('-0', '0') else s
def note(text):
    _lines.append('# ' + text)
def chk(sec, kind, item, x, exp, atol, rtol=0.0):
    """one check line: SECTION KIND ITEM X EXPECTED ABSTOL RELTOL (x None -> '-', exp complex -> 're,im')"""
    xs = '-' if x is None else (str(x) if isinstance(x, int) else _g(x))
    es = '%s,%s' % (_g(exp.real), _g(exp.imag)) if isinstance(exp, complex) else _g(exp)
    _lines.append('%d %s %s %s %s %.3g %.3g' % (sec, kind, item, xs, es, atol, rtol))
def emit_checks(case):
    _sys.stdout = _stdout
    print('# %s.check: expected results of %s.dyn, printed by %s.ref.py --check' % (case, case, case))
    print('# SECTION KIND ITEM X EXPECTED ABSTOL RELTOL   pass: |actual - expected| <= ABSTOL + RELTOL*|expected|')
    print('\n'.join(_lines))
# --- end of the check-file mode header ---
import math
A = 2.0; tf = 16.0
s = math.sqrt(2*A)
P = 4*s

def state(t):
    """(x, v, u) at t; at a crossing the right limit of u"""
    tau = t % P
    if tau < s:
        return A - tau*tau/2, -tau + 0.0, -1.0
    if tau < 3*s:
        q = tau - s
        return -s*q + q*q/2, -s + q, 1.0
    q = tau - 3*s
    return s*q - q*q/2, s - q, -1.0

crossings = [s*(2*j + 1) for j in range(int(tf/(2*s)) + 1) if s*(2*j + 1) <= tf]
print('A = %g m, sqrt(2 A) = %.12g s, period 4 sqrt(2 A) = %.12g s, crossings of x = 0 at %s s, speed there %.12g m/s'
      % (A, s, P, ', '.join('%.12g' % c for c in crossings), s))
print()
print('| t | x | v | u |')
print('|---|---|---|---|')
for t in [0, 1, 1.99, 2, 2.01, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16]:
    x, v, u = state(t)
    print('| %g | %.12g | %.12g | %g |' % (t, x, v, u))

if CHECK:
    TS = [0.5*i for i in range(1, 33)]
    EV = [t for t in TS if any(abs(t - c) < 1e-9 for c in crossings)]
    note('section 1 (TR), closed form (the ref script); events located to 1e-12*T, integration at rtol 1e-6. Between the crossings')
    note('x is a parabola that every BDF order >= 2 integrates exactly; each crossing restarts the integration at order 1, whose')
    note('first steps may err by ~rtol*A: over the 4 crossings tol 5e-5 of A = 2 m for x and of the peak speed 2 m/s for v.')
    note('x and v are continuous at the crossings t = 2, 6, 10, 14 (grid points: the table has two rows there, both within tolerance)')
    for t in TS: chk(1, 'tr', 'x', t, state(t)[0], 1e-4)
    for t in TS: chk(1, 'tr', 'v', t, state(t)[1], 1e-4)
    note('section 1 (TR): the relay output u = -sgn(x) is exactly -1 or +1 away from the crossings (tol 1e-12); at 1.99 and 2.01 s,')
    note('10 ms before and after the first crossing, x = +-0.01995 m and u = -1, +1: the crossing is at 2 s to better than 10 ms')
    for t in TS:
        if t not in EV: chk(1, 'tr', 'u', t, state(t)[2], 1e-12)
    for t in [1.99, 2.01]:
        x, v, u = state(t)
        chk(1, 'tr', 'x', t, x, 1e-4)
        chk(1, 'tr', 'v', t, v, 1e-4)
        chk(1, 'tr', 'u', t, u, 1e-12)
    emit_checks('ev_relay_oscillator')
