#!/usr/bin/python3
"""Reference for ev_coulomb_stop (closed form, Python standard library only).
Model: m v' = -dryf(v), dryf(v) = R0 sat(k0 v/R0) (/LIN/ B=k0, L=-R0/k0, U=R0/k0, SL=SU=0), R0 = mu m g; v(0) = v0 > 0, x(0) = 0.
With a = mu g, vc = R0/k0 (the corner of the characteristic), tau = m/k0, tc = (v0 - vc)/a:
  sliding   0 <= t <= tc:  v = v0 - a t,  x = v0 t - a t^2/2,  friction force R0, acceleration -a  (exactly Coulomb)
  stopping  t >= tc:       v = vc exp(-(t - tc)/tau),  x = xc + vc tau (1 - exp(-(t - tc)/tau)),  xc = (v0^2 - vc^2)/(2 a)
  final position xf = xc + vc tau = (v0^2 + vc^2)/(2 a)
Ideal Coulomb friction (k0 -> inf): stop at v0/(mu g), final position v0^2/(2 mu g); the regularised model stops the sliding
tau = m/k0 earlier and ends vc^2/(2 a) further."""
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
m = 1.0; mu = 0.5; g = 10.0; k0 = 1e4; v0 = 5.0; tf = 2.0
R0 = mu*m*g; a = mu*g; vc = R0/k0; tau = m/k0
tc = (v0 - vc)/a
xc = (v0*v0 - vc*vc)/(2*a)
xf = (v0*v0 + vc*vc)/(2*a)

def state(t):
    """(xB, Bx, aB, I.R) of the regularised model"""
    if t <= tc:
        return v0*t - a*t*t/2, v0 - a*t, -a, R0
    e = math.exp(-(t - tc)/tau)
    v = vc*e
    return xc + vc*tau*(1 - e), v, -k0*v/m + 0.0, k0*v

def ideal(t):
    ts = v0/a
    t = min(t, ts)
    return v0*t - a*t*t/2, v0 - a*t

print('a = mu g = %g m/s^2, corner velocity vc = R0/k0 = %g m/s, time constant m/k0 = %g s' % (a, vc, tau))
print('ideal Coulomb: stop at v0/(mu g) = %.12g s, final position v0^2/(2 mu g) = %.12g m' % (v0/a, v0*v0/(2*a)))
print('regularised: corner (the event) at tc = (v0 - vc)/(mu g) = %.12g s, x(tc) = %.12g m, final position %.12g m'
      % (tc, xc, xf))
print()
print('| t | xB | Bx | aB | I.R | xB ideal | Bx ideal |')
print('|---|---|---|---|---|---|---|')
for t in [0, 0.2, 0.4, 0.6, 0.8, 0.9, 0.99, 0.999, tc, 1.0, 1.001, 1.01, 1.5, 2.0]:
    x, v, acc, f = state(t)
    xi, vi = ideal(t)
    print('| %.6g | %.12g | %.10g | %.10g | %.10g | %.12g | %.10g |' % (t, x, v, acc, f, xi, vi))

if CHECK:
    SLIDE = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.99, 0.999]
    TAIL = [1.0, 1.001]
    STOP = [1.01, 1.1, 1.5, 2.0]
    note('section 1 (TR), closed form of the regularised model (the ref script); events located to 1e-12*T, integration at rtol 1e-6.')
    note('Sliding (t < tc = (v0 - vc)/(mu g) = 0.9999 s): exactly Coulomb, xB = v0 t - mu g t^2/2 (tol 1e-5 m: 4e-6 of the 2.5 m;')
    note('order-1 start steps may err by ~rtol*xB), Bx = v0 - mu g t (linear in t, every BDF order is exact: tol 5e-6 = 1e-6 of v0),')
    note('friction I.R = R0 = mu m g and aB = -mu g exactly (tol 1e-9)')
    for t in SLIDE: chk(1, 'tr', 'xB', t, state(t)[0], 1e-5)
    for t in SLIDE: chk(1, 'tr', 'Bx', t, state(t)[1], 5e-6)
    for t in SLIDE: chk(1, 'tr', 'aB', t, state(t)[2], 1e-9)
    for t in SLIDE: chk(1, 'tr', 'I.R', t, state(t)[3], 1e-9)
    note('section 1 (TR): after the corner the velocity decays as vc exp(-(t - tc) k0/m), vc = R0/k0 = 5e-4 m/s, m/k0 = 1e-4 s:')
    note('t = 1 s is one time constant after tc. Bx tol 2e-8 m/s (4e-5 of vc; the error weight is rtol |Bx| + atol = 1.2e-9),')
    note('I.R = k0 Bx and aB = -k0 Bx/m tol 2e-4 (4e-5 of R0); xB tol 1e-5 m as above (the regularisation moves xB by < 5e-8 m only,')
    note('so the xB checks cannot tell the ideal from the regularised model: the ideal final position v0^2/(2 mu g) = 2.5 m is within them)')
    for t in TAIL:
        x, v, acc, f = state(t)
        chk(1, 'tr', 'xB', t, x, 1e-5)
        chk(1, 'tr', 'Bx', t, v, 2e-8)
        chk(1, 'tr', 'aB', t, acc, 2e-4)
        chk(1, 'tr', 'I.R', t, f, 2e-4)
    note('section 1 (TR): stopped (t >= 1.01 s, 100 time constants after tc): xB = (v0^2 + vc^2)/(2 mu g) = 2.500000025 m (tol 1e-5 m),')
    note('Bx = 0 (tol 1e-9 = atol), I.R = 0 and aB = 0 (tol 1e-5 N, 1e-5 m/s^2: k0 atol)')
    for t in STOP:
        x, v, acc, f = state(t)
        chk(1, 'tr', 'xB', t, x, 1e-5)
        chk(1, 'tr', 'Bx', t, v, 1e-9)
        chk(1, 'tr', 'aB', t, acc, 1e-5)
        chk(1, 'tr', 'I.R', t, f, 1e-5)
    emit_checks('ev_coulomb_stop')
