#!/usr/bin/python3
"""Reference for ev_coupling_masses (closed form, Python standard library only).
Model: mass A (m1) starts at x = 0 with velocity v10 and is pushed by the constant force F; mass B (m2) rests at x = d.
The switch S1 A-B closes when xA >= d (A reaches B) and joins the two velocities: a plastic impact, an impulsive
re-initialisation in which the momentum m1 A + m2 B is conserved (analyses.md 2: C across variables jump conserving
sum(C V) over the cut-set the jump crosses). Afterwards both move together, still pushed by F.
  before te:  xA = v10 t + F t^2/(2 m1),  A = v10 + F t/m1,  xB = d,  B = 0,  I.S1 = 0
  te = (sqrt(v10^2 + 2 F d/m1) - v10)/(F/m1),  A(te-) = sqrt(v10^2 + 2 F d/m1)
  after te:   A = B = V(t) = (m1 A(te-) + F (t - te))/(m1 + m2),  xA = xB = d + m1 A(te-) u/M + F u^2/(2 M), u = t - te, M = m1 + m2
              I.S1 = m2 F/M (the switch carries the force that accelerates B)
  momentum    p = m1 A + m2 B = m1 v10 + F t before and after (the impact adds nothing)."""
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
m1 = 2.0; m2 = 3.0; F = 6.0; v10 = 1.0; d = 1.0; tf = 2.0
M = m1 + m2
vi = math.sqrt(v10*v10 + 2*F*d/m1)
te = (vi - v10)/(F/m1)

def state(t):
    """(xA, xB, A, B, p, I.S1)"""
    if t < te:
        vA = v10 + F*t/m1
        return v10*t + F*t*t/(2*m1), d, vA, 0.0, m1*vA, 0.0
    u = t - te
    V = (m1*vi + F*u)/M
    x = d + m1*vi*u/M + F*u*u/(2*M)
    return x, x, V, V, M*V, m2*F/M

print('impact at te = (sqrt(v10^2 + 2 F d/m1) - v10)/(F/m1) = %.15g s at A = %.15g m/s; momentum %.15g N.s' % (te, vi, m1*vi))
print('common velocity just after: m1 A/(m1 + m2) = %.15g m/s (kinetic energy %.12g J before, %.12g J after)'
      % (m1*vi/M, m1*vi*vi/2, (m1*vi)**2/(2*M)))
print()
print('| t | xA | xB | A | B | p | I.S1 |')
print('|---|---|---|---|---|---|---|')
for t in [0, 0.2, 0.4, 0.54, te, 0.55, 0.6, 1.0, 1.5, 2.0]:
    print('| %.12g | ' % t + ' | '.join('%.12g' % v for v in state(t)) + ' |')

if CHECK:
    BEFORE = [0.1, 0.2, 0.3, 0.4, 0.5, 0.54]
    AFTER = [0.55, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0]
    names = ['xA', 'xB', 'A', 'B', 'p', 'I.S1']
    note('section 1 (TR), closed form (the ref script); events located to 1e-12*T, integration at rtol 1e-6. Before the impact')
    note('(te = (sqrt 7 - 1)/3 = 0.5485838 s): xA = t + 1.5 t^2 (quadratic: tol 1e-6 m for order-1 start steps), A = 1 + 3 t and')
    note('p = 2 + 6 t (linear in t, exact: tol 1e-6), B at rest at xB = 1, the open switch carries no force (tol 1e-9)')
    tols = [1e-6, 1e-9, 1e-6, 1e-9, 1e-6, 1e-9]
    for t in BEFORE:
        for i in range(6): chk(1, 'tr', names[i], t, state(t)[i], tols[i])
    note('section 1 (TR): after the impact both masses move together: the momentum 2 sqrt 7 of A is shared, A = B = (2 sqrt 7 +')
    note('6 (t - te))/5, and p = 2 + 6 t as before (the impulsive re-initialisation conserves momentum; a re-initialisation step of')
    note('1e-9 T adds only F h = 1.2e-8). Velocities and p tol 1e-6 (4e-7 of their range), positions 1e-5 m (quadratic after a')
    note('restart at order 1), the switch force m2 F/(m1 + m2) = 3.6 N (an algebraic constant: tol 1e-6 N)')
    tols = [1e-5, 1e-5, 1e-6, 1e-6, 1e-6, 1e-6]
    for t in AFTER:
        for i in range(6): chk(1, 'tr', names[i], t, state(t)[i], tols[i])
    emit_checks('ev_coupling_masses')
