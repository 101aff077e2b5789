#!/usr/bin/python3
"""Reference for ev_drop_on_spring (closed form, Python standard library only).
Model: m y'' = -m g + Fs(y), Fs = -k y for y < 0 (spring compressed), 0 for y >= 0; y(0) = h0, y'(0) = 0.
  free fall      0 <= t <= t1:  y = h0 - g t^2/2,  t1 = sqrt(2 h0/g),  impact speed v0 = g t1 = sqrt(2 g h0)
  contact        s = t - t1 in [0, tc]:  y = -g/w^2 + (g/w^2) cos(w s) - (v0/w) sin(w s),  w = sqrt(k/m)
                 (y = 0 again at tc = 2 (pi - atan(v0 w/g))/w, leaving at +v0: no damping, energy kept)
  flight         u = s - tc in [0, 2 v0/g]:  y = v0 u - g u^2/2
  and periodically so with the period P = 2 v0/g + tc counted from t1."""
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
m = 1.0; g = 10.0; k = 1e4; h0 = 0.2; tf = 1.0
w = math.sqrt(k/m)
t1 = math.sqrt(2*h0/g)
v0 = g*t1
tc = 2*(math.pi - math.atan(v0*w/g))/w
P = 2*v0/g + tc

def state(t):
    """(yB, B, acc, I.STOP, phase) at t; at a contact start or end the right limit"""
    if t < t1:
        return h0 - g*t*t/2, -g*t + 0.0, -g, 0.0, 'fall'
    s = (t - t1) % P
    n = int((t - t1) // P)
    if s < tc:
        y = -g/w**2 + (g/w**2)*math.cos(w*s) - (v0/w)*math.sin(w*s)
        v = -(g/w)*math.sin(w*s) - v0*math.cos(w*s)
        return y, v, -g - k*y/m, k*y, 'contact %d' % (n + 1)
    u = s - tc
    return v0*u - g*u*u/2, v0 - g*u, -g, 0.0, 'flight %d' % (n + 1)

starts = []
t = t1
while t < tf:
    starts.append((t, t + tc))
    t += P
print('w = sqrt(k/m) = %.6g rad/s, first contact t1 = sqrt(2 h0/g) = %.12g s, impact speed v0 = %.12g m/s' % (w, t1, v0))
print('contact duration tc = 2 (pi - atan(v0 w/g))/w = %.12g s, period of the bounce P = 2 v0/g + tc = %.12g s' % (tc, P))
print('deepest compression y = -g/w^2 - sqrt((g/w^2)^2 + (v0/w)^2) = %.12g m, peak spring force %.12g N'
      % (-g/w**2 - math.hypot(g/w**2, v0/w), k*(g/w**2 + math.hypot(g/w**2, v0/w))))
print('contacts [s]: ' + ', '.join('%.12g-%.12g' % ab for ab in starts))
print()
print('| t | yB | B | acc | I.STOP | phase |')
print('|---|---|---|---|---|---|')
for t in [0, 0.1, 0.2, 0.21, 0.22, 0.23, 0.3, 0.4, 0.5, 0.6, 0.65, 0.7, 0.8, 0.9, 1.0]:
    y, v, a, f, ph = state(t)
    print('| %g | %.10g | %.10g | %.10g | %.10g | %s |' % (t, y, v, a, f, ph))

if CHECK:
    FALL = [0.05, 0.1, 0.15]
    C1 = [0.205, 0.21, 0.215, 0.22, 0.225, 0.23]
    FL1 = [0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6]
    C2 = [0.64, 0.65, 0.66]
    FL2 = [0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0]
    for t in C1: assert state(t)[4] == 'contact 1'
    for t in C2: assert state(t)[4] == 'contact 2'
    for t in FL1: assert state(t)[4] == 'flight 1'
    for t in FL2: assert state(t)[4] == 'flight 2'
    def group(ts, items):
        for item, col, tol in items:
            for t in ts: chk(1, 'tr', item, t, state(t)[col], tol)
    note('section 1 (TR), closed form (the ref script); events located to 1e-12*T, integration at rtol 1e-6. Free fall before the')
    note('first contact, y = h0 - g t^2/2, B = -g t: every BDF order >= 2 integrates it exactly, order-1 start steps may err by')
    note('~rtol*h0: tol 1e-5 of h0 for yB, 1e-6 of v0 for B (linear in t); acc = -g and I.STOP = 0 exactly (tol 1e-9)')
    group(FALL, [('yB', 0, 2e-6), ('B', 1, 2e-6), ('acc', 2, 1e-9), ('I.STOP', 3, 1e-9)])
    note('section 1 (TR): t = 0.2 s = t1 exactly, the first contact on a grid point (the table has the left and the right limit, the')
    note('right one is checked): yB = 0, B = -v0 = -2 (tol as above); acc = -g and I.STOP = 0 as the spring starts uncompressed')
    note('(tol 1e-3 m/s^2, 1e-3 N: the re-initialisation may take the algebraic values a step of 1e-9 T after the event, k v0 h = 2e-5 N)')
    chk(1, 'tr', 'yB', 0.2, 0.0, 2e-6)
    chk(1, 'tr', 'B', 0.2, -v0, 2e-6)
    chk(1, 'tr', 'acc', 0.2, -g, 1e-3)
    chk(1, 'tr', 'I.STOP', 0.2, 0.0, 1e-3)
    note('section 1 (TR): inside the first contact (0.2-0.232415 s; half an oscillation at w = 100 rad/s, deepest compression 0.0210 m,')
    note('peak force 210 N): yB tol 1e-4 of the compression, B 1e-4 of v0, I.STOP = k yB and acc = -g - k yB/m 1e-4 of the peak')
    group(C1, [('yB', 0, 2e-6), ('B', 1, 2e-4), ('acc', 2, 0.02), ('I.STOP', 3, 0.02)])
    note('section 1 (TR): flight after the first bounce (leaves at +v0 at t1 + tc = 0.2324151 s, apex h0): the rebound speed carries the')
    note('integration error of the contact (~1e-5 of v0 per bounce at rtol 1e-6): tol 5e-5 of v0 for B, 2.5e-4 of h0 for yB; acc, I.STOP exact')
    group(FL1, [('yB', 0, 5e-5), ('B', 1, 1e-4), ('acc', 2, 1e-9), ('I.STOP', 3, 1e-9)])
    note('section 1 (TR): inside the second contact (0.6324151-0.6648302 s): its start inherits the flight error (1e-5 m at 2 m/s shifts')
    note('it by ~5e-6 s) and inside the contact B changes at up to w v0 = 200 m/s^2: tol 1e-4 m, 3e-3 m/s, 1 N, 1 m/s^2')
    group(C2, [('yB', 0, 1e-4), ('B', 1, 3e-3), ('acc', 2, 1.0), ('I.STOP', 3, 1.0)])
    note('section 1 (TR): flight after the second bounce (two contacts of integration error): tol 1.5e-4 of v0 for B, 5e-4 of h0 for yB')
    group(FL2, [('yB', 0, 1e-4), ('B', 1, 3e-4), ('acc', 2, 1e-9), ('I.STOP', 3, 1e-9)])
    emit_checks('ev_drop_on_spring')
