#!/usr/bin/python3
"""Reference for ev_two_blocks_friction (closed form, Python standard library only).
Two independent blocks, m v' = F(t) - R sgn(v), x' = v, Filippov solution; F = c (t - t1) from t1 on block A only.
Block A (mA, RA, vA0):
  sliding   0 <= t <= tsA = mA vA0/RA:  v = vA0 - (RA/mA) t,  x = vA0 t - RA t^2/(2 mA),  friction RA
  stuck     tsA <= t <= tb = t1 + RA/c:  v = 0,  x = xsA = mA vA0^2/(2 RA),  friction = F(t)
  slipping  t >= tb:  v = c (t - tb)^2/(2 mA),  x = xsA + c (t - tb)^3/(6 mA),  friction RA
Block B (mB, RB, vB0), no force but its friction:
  sliding   0 <= t <= tsB = mB vB0/RB:  v = vB0 - (RB/mB) t,  x = vB0 t - RB t^2/(2 mB),  friction RB
  stuck     t >= tsB:  v = 0,  x = xsB = mB vB0^2/(2 RB),  friction 0
Both are stuck on [max(tsA, tsB), tb]: two sliding modes at once."""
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
mA = 2.0; RA = 4.0; vA0 = 3.0; mB = 1.0; RB = 2.0; vB0 = 2.0; c = 2.0; t1 = 2.0; tf = 6.0
tsA = mA*vA0/RA; xsA = mA*vA0*vA0/(2*RA); tb = t1 + RA/c
tsB = mB*vB0/RB; xsB = mB*vB0*vB0/(2*RB)

def force(t):
    return c*(t - t1) if t >= t1 else 0.0

def block_a(t):
    """(xA, Ax, I.FA)"""
    if t <= tsA:
        return vA0*t - RA*t*t/(2*mA), vA0 - RA*t/mA, RA
    if t <= tb:
        return xsA, 0.0, force(t)
    u = t - tb
    return xsA + c*u**3/(6*mA), c*u*u/(2*mA), RA

def block_b(t):
    """(xB, Bx, I.FB)"""
    if t <= tsB:
        return vB0*t - RB*t*t/(2*mB), vB0 - RB*t/mB, RB
    return xsB, 0.0, 0.0

print('A stops at tsA = mA vA0/RA = %.12g s at xsA = %.12g m and breaks away at tb = t1 + RA/c = %.12g s;' % (tsA, xsA, tb))
print('B stops at tsB = mB vB0/RB = %.12g s at xsB = %.12g m and stays' % (tsB, xsB))
print()
print('| t | xA | Ax | I.FA | xB | Bx | I.FB |')
print('|---|---|---|---|---|---|---|')
for t in [0, 0.5, 0.99, 1.0, 1.25, 1.5, 1.8, 2.0, 3.0, 3.99, 4.0, 4.5, 5.0, 6.0]:
    a = block_a(t); b = block_b(t)
    print('| %.6g | %.12g | %.10g | %.10g | %.12g | %.10g | %.10g |' % ((t,) + a + b))

if CHECK:
    note('section 1 (TR), closed form of the Filippov solution (the ref script); integration at the default rtol 1e-6, atol 1e-9.')
    note('Both sliding (t < tsB = 1 s): x = v0 t - R t^2/(2m) (tol 1e-5 m; order-1 start steps err by ~rtol*x), v = v0 - (R/m) t')
    note('(linear: tol 3e-6), friction I.F = R exactly (tol 1e-9)')
    for t in [0.25, 0.5, 0.75, 0.99]:
        xa, va, fa = block_a(t); xb, vb, fb = block_b(t)
        chk(1, 'tr', 'xA', t, xa, 1e-5); chk(1, 'tr', 'Ax', t, va, 3e-6); chk(1, 'tr', 'I.FA', t, fa, 1e-9)
        chk(1, 'tr', 'xB', t, xb, 1e-5); chk(1, 'tr', 'Bx', t, vb, 3e-6); chk(1, 'tr', 'I.FB', t, fb, 1e-9)
    note('section 1 (TR): B stuck (the first sliding mode, on Bx = 0, from tsB = 1 s) while A still slides (to tsA = 1.5 s): B at')
    note('xsB = mB vB0^2/(2 RB) = 1 m, Bx = 0 (tol 1e-6: the constraint holds it to Newton accuracy), I.FB = 0 (tol 1e-6); A as before')
    for t in [1.01, 1.25, 1.49]:
        xa, va, fa = block_a(t); xb, vb, fb = block_b(t)
        chk(1, 'tr', 'xA', t, xa, 1e-5); chk(1, 'tr', 'Ax', t, va, 3e-6); chk(1, 'tr', 'I.FA', t, fa, 1e-9)
        chk(1, 'tr', 'xB', t, xb, 1e-5); chk(1, 'tr', 'Bx', t, vb, 1e-6); chk(1, 'tr', 'I.FB', t, fb, 1e-6)
    note('section 1 (TR): both stuck (two sliding modes at once, tsA = 1.5 s < t < tb = t1 + RA/c = 4 s): A at xsA = 2.25 m, B at')
    note('1 m, both at rest (tol 1e-6 m/s); A\'s friction balances the ramp, I.FA = c (t - t1) after t1 (its equivalent value, in')
    note('the local error test: tol 1e-5 N), I.FB = 0 (tol 1e-6)')
    for t in [1.51, 1.8, 1.99, 2.01, 2.5, 3.0, 3.5, 3.99]:
        xa, va, fa = block_a(t); xb, vb, fb = block_b(t)
        chk(1, 'tr', 'xA', t, xa, 1e-5); chk(1, 'tr', 'Ax', t, va, 1e-6); chk(1, 'tr', 'I.FA', t, fa, 1e-5)
        chk(1, 'tr', 'xB', t, xb, 1e-5); chk(1, 'tr', 'Bx', t, vb, 1e-6); chk(1, 'tr', 'I.FB', t, fb, 1e-6)
    note('section 1 (TR): A slips after its break-away (t > tb = 4 s; its sliding mode leaves the set, B\'s goes on): Ax = c (t -')
    note('tb)^2/(2 mA), xA = xsA + c (t - tb)^3/(6 mA) (tol 1e-5 m/s, 2e-5 m: as in ev_coulomb_breakaway), I.FA = RA (tol 1e-9);')
    note('B still at 1 m, at rest, I.FB = 0')
    for t in [4.01, 4.25, 4.5, 5.0, 5.5, 6.0]:
        xa, va, fa = block_a(t); xb, vb, fb = block_b(t)
        chk(1, 'tr', 'xA', t, xa, 2e-5); chk(1, 'tr', 'Ax', t, va, 1e-5); chk(1, 'tr', 'I.FA', t, fa, 1e-9)
        chk(1, 'tr', 'xB', t, xb, 1e-5); chk(1, 'tr', 'Bx', t, vb, 1e-6); chk(1, 'tr', 'I.FB', t, fb, 1e-6)
    emit_checks('ev_two_blocks_friction')
