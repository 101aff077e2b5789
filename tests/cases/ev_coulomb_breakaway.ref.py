#!/usr/bin/python3
"""Reference for ev_coulomb_breakaway (closed form, Python standard library only).
Model: m v' = F(t) - R0 sgn(v), F = c (t - t1) for t >= t1 (0 before), v(0) = v0 > 0, x(0) = 0; Filippov solution.
  sliding   0 <= t <= ts = m v0/R0:  v = v0 - (R0/m) t,  x = v0 t - R0 t^2/(2 m),  friction R0,  acceleration -R0/m
  stuck     ts <= t <= tb = t1 + R0/c:  v = 0,  x = xs = m v0^2/(2 R0),  friction = F(t) (the equivalent value F/R0 in [0, 1])
  slipping  t >= tb:  m v' = F - R0 = c (t - tb):  v = c (t - tb)^2/(2 m),  x = xs + c (t - tb)^3/(6 m),  friction R0"""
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
m = 2.0; R0 = 4.0; v0 = 3.0; c = 2.0; t1 = 2.0; tf = 6.0
ts = m*v0/R0
xs = m*v0*v0/(2*R0)
tb = t1 + R0/c

def force(t):
    return c*(t - t1) if t >= t1 else 0.0

def state(t):
    """(xB, Bx, aB, I.R): I.R is the friction element's through variable, R0*sgn(v) (its equivalent value while stuck)"""
    if t <= ts:
        return v0*t - R0*t*t/(2*m), v0 - R0*t/m, -R0/m, R0
    if t <= tb:
        return xs, 0.0, 0.0, force(t)
    u = t - tb
    return xs + c*u**3/(6*m), c*u*u/(2*m), c*u/m, R0

print('stop at ts = m v0/R0 = %.12g s at xs = m v0^2/(2 R0) = %.12g m; break-away at tb = t1 + R0/c = %.12g s' % (ts, xs, tb))
print()
print('| t | xB | Bx | aB | I.R |')
print('|---|---|---|---|---|')
for t in [0, 0.5, 1.0, 1.49, 1.5, 1.8, 2.0, 2.5, 3.0, 3.5, 3.99, 4.0, 4.5, 5.0, 5.5, 6.0]:
    x, v, acc, f = state(t)
    print('| %.6g | %.12g | %.10g | %.10g | %.10g |' % (t, x, v, acc, f))

if CHECK:
    SLIDE = [0.25, 0.5, 0.75, 1.0, 1.25, 1.49]
    REST = [1.51, 1.6, 1.8, 1.99]
    STUCK = [2.01, 2.5, 3.0, 3.5, 3.99]
    SLIP = [4.01, 4.25, 4.5, 5.0, 5.5, 6.0]
    note('section 1 (TR), closed form of the Filippov solution (the ref script); integration at the default rtol 1e-6, atol 1e-9.')
    note('Sliding (t < ts = m v0/R0 = 1.5 s): xB = v0 t - R0 t^2/(2m) (tol 1e-5 m: 4e-6 of the 2.25 m; order-1 start steps err by')
    note('~rtol*xB), Bx = v0 - (R0/m) t (linear: tol 3e-6 = 1e-6 of v0), friction I.R = R0 and aB = -R0/m exactly (tol 1e-9)')
    for t in SLIDE: chk(1, 'tr', 'xB', t, state(t)[0], 1e-5)
    for t in SLIDE: chk(1, 'tr', 'Bx', t, state(t)[1], 3e-6)
    for t in SLIDE: chk(1, 'tr', 'aB', t, state(t)[2], 1e-9)
    for t in SLIDE: chk(1, 'tr', 'I.R', t, state(t)[3], 1e-9)
    note('section 1 (TR): at rest (ts < t < t1 = 2 s), the sliding mode on Bx = 0: xB = m v0^2/(2 R0) = 2.25 m (tol 1e-5 m), Bx = 0')
    note('(|Bx| < 1e-6: the constraint of the sliding system holds it to Newton accuracy), aB = 0 and the friction I.R = 0: nothing')
    note('else acts (tol 1e-6)')
    for t in REST:
        x, v, acc, f = state(t)
        chk(1, 'tr', 'xB', t, x, 1e-5)
        chk(1, 'tr', 'Bx', t, v, 1e-6)
        chk(1, 'tr', 'aB', t, acc, 1e-6)
        chk(1, 'tr', 'I.R', t, f, 1e-6)
    note('section 1 (TR): stuck under the ramp (t1 < t < tb = t1 + R0/c = 4 s): still at rest, the friction balances the pull,')
    note('I.R = c (t - t1) (its equivalent value, in the local error test: tol 1e-5 N = 2.5e-6 of R0); xB, Bx, aB as at rest')
    for t in STUCK:
        x, v, acc, f = state(t)
        chk(1, 'tr', 'xB', t, x, 1e-5)
        chk(1, 'tr', 'Bx', t, v, 1e-6)
        chk(1, 'tr', 'aB', t, acc, 1e-6)
        chk(1, 'tr', 'I.R', t, f, 1e-5)
    note('section 1 (TR): slipping after the break-away (t > tb = 4 s): Bx = c (t - tb)^2/(2m), xB = xs + c (t - tb)^3/(6m), aB =')
    note('c (t - tb)/m (tol 1e-5 m/s, 2e-5 m, 1e-5 m/s^2: the local errors of rtol 1e-6 of 2 m/s and 3.6 m add up over the order-1')
    note('restart and ~150 steps; the run errs by 2e-6 m on xB), friction I.R = R0')
    note('exactly (tol 1e-9)')
    for t in SLIP:
        x, v, acc, f = state(t)
        chk(1, 'tr', 'xB', t, x, 2e-5)
        chk(1, 'tr', 'Bx', t, v, 1e-5)
        chk(1, 'tr', 'aB', t, acc, 1e-5)
        chk(1, 'tr', 'I.R', t, f, 1e-9)
    emit_checks('ev_coulomb_breakaway')
