#!/usr/bin/python3
"""Reference for ev_stick_slip (closed form, Python standard library only).
Model: m v' = -k x - R0 sgn(v - vb), x' = v, x(0) = v(0) = 0; Filippov solution. w = sqrt(k/m).
  slip 1   0 <= t <= t1:  friction +R0 on the block (v < vb): x = (R0/k)(1 - cos wt), v = (R0/(m w)) sin wt, until v = vb:
           t1 = asin(vb m w/R0)/w (needs R0/(m w) > vb); the force there, k x1 < R0, so the block sticks
  stick    t1 <= t <= t2:  v = vb, x = x1 + vb (t - t1), friction = k x (the equivalent value in [-R0, R0]) until k x = R0:
           t2 = t1 + (R0/k - x1)/vb
  slip 2   t >= t2:  friction +R0 again, the block falls behind: x = R0/k + (vb/w) sin w(t - t2), v = vb cos w(t - t2)
           (until it meets the belt speed again tangentially at t2 + 2 pi/w, after tf)
I.R is the friction element's through variable R0 sgn(v - vb) (the force on the block is -I.R); I.SPRING = k x."""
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
m = 1.0; k = 4.0; R0 = 2.0; vb = 0.5; tf = 3.0
w = math.sqrt(k/m)
t1 = math.asin(vb*m*w/R0)/w
x1 = R0/k*(1 - math.cos(w*t1))
t2 = t1 + (R0/k - x1)/vb

def state(t):
    """(xB, Bx, I.R, I.SPRING)"""
    if t <= t1:
        x = R0/k*(1 - math.cos(w*t)); v = R0/(m*w)*math.sin(w*t); f = -R0
    elif t <= t2:
        x = x1 + vb*(t - t1); v = vb; f = -k*x
    else:
        x = R0/k + vb/w*math.sin(w*(t - t2)); v = vb*math.cos(w*(t - t2)); f = -R0
    return x, v, f, k*x

print('w = %.12g rad/s; sticks at t1 = %.12g s (x1 = %.12g m), slips again at t2 = %.12g s (x = R0/k = %.12g m)'
      % (w, t1, x1, t2, R0/k))
print()
print('| t | xB | Bx | I.R | I.SPRING |')
print('|---|---|---|---|---|')
for t in [0, 0.1, 0.2, t1, 0.3, 0.5, 0.8, 1.1, t2, 1.2, 1.5, 2.0, 2.5, 3.0]:
    x, v, f, fs = state(t)
    print('| %.10g | %.12g | %.10g | %.10g | %.10g |' % (t, x, v, f, fs))

if CHECK:
    SLIP1 = [0.05, 0.1, 0.15, 0.2, 0.25]
    STICK = [0.3, 0.5, 0.7, 0.9, 1.1]
    SLIP2 = [1.15, 1.3, 1.5, 2.0, 2.5, 3.0]
    note('section 1 (TR), closed form of the Filippov solution (the ref script); integration at the default rtol 1e-6, atol 1e-9.')
    note('Slip 1 (t < t1 = asin(vb m w/R0)/w = pi/12 s): xB = (R0/k)(1 - cos wt), Bx = (R0/(m w)) sin wt (tol 1e-6 m, 1e-6 m/s:')
    note('rtol 1e-6 of the 0.5 m scale), friction I.R = -R0 exactly (tol 1e-9), I.SPRING = k xB (tol 4e-6 N)')
    for t in SLIP1:
        x, v, f, fs = state(t)
        chk(1, 'tr', 'xB', t, x, 1e-6)
        chk(1, 'tr', 'Bx', t, v, 1e-6)
        chk(1, 'tr', 'I.R', t, f, 1e-9)
        chk(1, 'tr', 'I.SPRING', t, fs, 4e-6)
    note('section 1 (TR): stuck to the belt (t1 < t < t2 = t1 + (R0/k - x1)/vb = 1.1278 s), the sliding mode on Bx - Belt = 0: Bx = vb')
    note('(tol 1e-6: the constraint holds it to Newton accuracy), xB = x1 + vb (t - t1) (tol 1e-5 m: t1 is located on the path of')
    note('slip 1, integrated at rtol 1e-6), the friction balances the spring: I.R = -k xB, I.SPRING = k xB (tol 4e-5 N)')
    for t in STICK:
        x, v, f, fs = state(t)
        chk(1, 'tr', 'xB', t, x, 1e-5)
        chk(1, 'tr', 'Bx', t, v, 1e-6)
        chk(1, 'tr', 'I.R', t, f, 4e-5)
        chk(1, 'tr', 'I.SPRING', t, fs, 4e-5)
    note('section 1 (TR): slip 2 (t > t2): xB = R0/k + (vb/w) sin w(t - t2), Bx = vb cos w(t - t2) (tol 1e-5 m, 1e-5 m/s: the')
    note('exit is tangential, located on the interpolant of the equivalent value, and the phase error of t2 (~1e-8 s) and the')
    note('integration error add up over two rad), I.R = -R0 exactly (tol 1e-9), I.SPRING = k xB (tol 4e-5 N)')
    for t in SLIP2:
        x, v, f, fs = state(t)
        chk(1, 'tr', 'xB', t, x, 1e-5)
        chk(1, 'tr', 'Bx', t, v, 1e-5)
        chk(1, 'tr', 'I.R', t, f, 1e-9)
        chk(1, 'tr', 'I.SPRING', t, fs, 4e-5)
    emit_checks('ev_stick_slip')
