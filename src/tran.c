/* tran.c — the transient analysis (analyses.md 2): consistent initial values, the BDF
 * integrator stepping from one known discontinuity to the next, rows from its interpolant.
 *
 * Discontinuities known in advance — table abscissas and /LIN/ corners of functions of time,
 * pulse corners, rnd/gauss hold times, comparisons and kinks of expressions of time only — are
 * found before the run (breakpoints). Every step lands on the next one exactly; the step that
 * ends there sees the left limit, and a restart there sees the right limit: expressions of time
 * are evaluated a hair (delta) before or after the breakpoint, so `time < .5` at t = .5 takes the
 * branch its crossing gives, not its rounded value.
 *
 * Consistent values (at t0 and after each breakpoint) come from one tiny implicit Euler step of
 * length h: solving F(t + h, x0 + h*y, y) = 0 for y gives the derivatives of the states and the
 * algebraic unknowns at the right limit, also where they jump, and keeps states continuous
 * unless the constraints force them to jump (then momentum balances come out of the step).
 *
 * Switching functions that depend on the solution (state events) are located on the
 * interpolant and the run restarts there. When neither branch of one is consistent (the dynamics
 * push the solution back onto g = 0 from both sides), the run follows the sliding mode on the
 * augmented system of slide.h (Filippov: the discontinuous expression replaced by its convex
 * combination, g = 0 added), until the equivalent value leaves [-1, 1]; see "sliding modes".
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "analysis.h"
#include "bdf.h"
#include "plot.h"
#include "slide.h"

/* ---- items -------------------------------------------------------------------------------------- */

typedef struct readset {
  const mp_system *s;
  unsigned char *mark;
  item_prog *ip;
} readset;

static void note_read(void *user, int var) {
  readset *r = user;
  const mp_system *s = r->s;
  int k = var < s->nvars ? s->var_unk[var] : -1;
  if (k < 0 && var < s->nvars) k = s->dvar_unk[var];
  if (k >= 0) {
    if (!r->mark[k]) {
      r->mark[k] = 1;
      r->ip->read[r->ip->nread++] = k;
    }
  } else if (var != s->src_var) {
    r->ip->nread = -1 - s->n; /* a definition or another variable: rows take the full path */
  }
}

item_prog *items_compile(mp_system *s, const m_item *items, int n) {
  item_prog *ip = xcalloc(1, sizeof *ip);
  ip->n = n;
  xnode **outs = xmalloc(sizeof(xnode *) * (size_t)(n + 1));
  for (int i = 0; i < n; i++) outs[i] = items[i].x;
  ip->prog = xprog_compile(s->pool, n, outs);
  ip->out = xcalloc((size_t)n + 1, sizeof(double));
  ip->read = xmalloc(sizeof(int) * (size_t)(s->n + 1));
  readset r = {s, xcalloc((size_t)s->n + 1, 1), ip};
  for (int i = 0; i < n && ip->nread >= 0; i++) x_foreach_var(s->pool, outs[i], note_read, &r);
  if (ip->nread < 0) ip->nread = -1;
  free(r.mark);
  free(outs);
  return ip;
}

void items_free(item_prog *ip) {
  if (!ip) return;
  xprog_free(ip->prog);
  free(ip->out);
  free(ip->read);
  free(ip);
}

/* Items at time t from the integrator's polynomial, interpolating only the unknowns they read
 * when that is known (a big model printing a few items). x and xd are scratch, n long. */
static void items_eval_interp(mp_system *s, item_prog *ip, const bdf *b, double t, double *x, double *xd) {
  if (ip->nread < 0) {
    bdf_interp(b, t, x, xd);
    items_eval(s, ip, t, x, xd);
    return;
  }
  bdf_interp_some(b, t, ip->read, ip->nread, x, xd);
  for (int k = 0; k < ip->nread; k++) {
    int i = ip->read[k];
    s->vals[s->unk_var[i]] = x[i];
    if (s->unk_dvar[i] >= 0) s->vals[s->unk_dvar[i]] = xd[i];
  }
  s->vals[s->src_var] = 1;
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  xprog_eval(ip->prog, &ev, ip->out);
}

void items_eval(mp_system *s, item_prog *ip, double t, const double *x, const double *xd) {
  form_set(s, t, x, xd);
  s->vals[s->src_var] = 1;
  form_eval_outdefs(s, t);
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  xprog_eval(ip->prog, &ev, ip->out);
}

/* ---- breakpoints and switching functions ------------------------------------------------------ */

typedef struct scanner {
  mp_system *s;
  double t0, tf;
  unsigned char *seen;
  dvec *bps;
  VEC(xnode *) modes;       /* switching quantities that depend on the solution */
  VEC(xnode *) mode_src;    /* the expression each comes from, for messages */
} scanner;

typedef struct varflag {
  const mp_system *s;
  int found;
} varflag;

static void flag_var(void *user, int var) {
  varflag *f = user;
  if (var != f->s->src_var) f->found = 1;
}

/* Does g depend on the solution (not only on time and constants)? */
static int depends_on_solution(mp_system *s, xnode *g) {
  varflag f = {s, 0};
  x_foreach_var(s->pool, g, flag_var, &f);
  return f.found;
}

static double eval_t(mp_system *s, xnode *g, double t) {
  xeval ev = {s->vals, t, NULL, NULL};
  return x_eval(s->pool, g, &ev);
}

static void add_bp(scanner *S, double t) {
  double T = S->tf - S->t0;
  if (isfinite(t) && t >= S->t0 - 1e-12 * T && t <= S->tf + 1e-12 * T) vec_push(*S->bps, t);
}

/* Times in [t0, tf] where g(t) = c: exact for affine g, by sampling and bisection otherwise. */
static void roots(scanner *S, xnode *g, double c) {
  mp_system *s = S->s;
  xnode *dg = x_diff_time(s->pool, g);
  if (dg->kind == X_NUM) {
    if (dg->num == 0) return;
    double g0 = eval_t(s, g, S->t0);
    /* g(t) = g0 + dg*(t - t0): the root in a form exact for g = time - c */
    double t = g->kind == X_TIME ? c : S->t0 + (c - g0) / dg->num;
    if (g->kind == X_SUB && g->args[0]->kind == X_TIME && g->args[1]->kind == X_NUM && dg->num == 1)
      t = c + g->args[1]->num;
    add_bp(S, t);
    return;
  }
  const int N = 4096;
  double ta = S->t0, fa = eval_t(s, g, ta) - c;
  if (fa == 0) add_bp(S, ta);
  for (int i = 1; i <= N; i++) {
    double tb = S->t0 + (S->tf - S->t0) * i / N, fb = eval_t(s, g, tb) - c;
    if (fb == 0) add_bp(S, tb);
    else if ((fa < 0 && fb > 0) || (fa > 0 && fb < 0)) {
      double lo = ta, hi = tb, flo = fa;
      for (int k = 0; k < 80 && hi - lo > 1e-15 * fmax(1, fabs(hi)); k++) {
        double mid = 0.5 * (lo + hi), fm = eval_t(s, g, mid) - c;
        if ((fm < 0) == (flo < 0)) {
          lo = mid;
          flo = fm;
        } else {
          hi = mid;
        }
      }
      add_bp(S, hi);
    }
    ta = tb;
    fa = fb;
  }
}

/* Integer crossings of an affine g (floor, ceil, mod). */
static void integer_crossings(scanner *S, xnode *g) {
  mp_system *s = S->s;
  double a = eval_t(s, g, S->t0), b = eval_t(s, g, S->tf);
  double lo = fmin(a, b), hi = fmax(a, b);
  if (!(hi - lo < 1e6)) return;
  for (double k = ceil(lo); k <= floor(hi); k++) roots(S, g, k);
}

static void add_mode(scanner *S, xnode *q, xnode *src) {
  vec_push(S->modes, q);
  vec_push(S->mode_src, src);
}

static void scan_node(scanner *S, xnode *e);

static void scan_switch(scanner *S, xnode *e) {
  mp_system *s = S->s;
  xpool *p = s->pool;
  xnode *zero = x_num(p, 0);
  switch (e->kind) {
    case X_LT: case X_LE: case X_GT: case X_GE: case X_EQ: case X_NE: {
      xnode *g = x_sub(p, e->args[0], e->args[1]);
      if (depends_on_solution(s, g)) add_mode(S, e, e);
      else if (x_reads_time(g)) roots(S, g, 0);
      return;
    }
    case X_NOT:
      if (depends_on_solution(s, e->args[0])) add_mode(S, e, e);
      else if (x_reads_time(e->args[0])) roots(S, e->args[0], 0);
      return;
    case X_UFN: {
      const xufn *f = xpool_ufn(p, e->u.ufn);
      xnode *g = e->args[0];
      if (depends_on_solution(s, g)) {
        /* one mode per corner: which side of it the argument is on */
        if (f->kind == UFN_TAB) {
          for (int i = 0; i < f->n; i++) add_mode(S, x_bin(p, X_GE, g, x_num(p, f->x[i])), e);
        } else if (f->kind == UFN_LIN) {
          if (isfinite(f->l)) add_mode(S, x_bin(p, X_GE, g, x_num(p, f->l)), e);
          if (isfinite(f->u)) add_mode(S, x_bin(p, X_GE, g, x_num(p, f->u)), e);
        }
      } else if (x_reads_time(g)) {
        if (f->kind == UFN_TAB)
          for (int i = 0; i < f->n; i++) roots(S, g, f->x[i]);
        else if (f->kind == UFN_LIN) {
          if (isfinite(f->l)) roots(S, g, f->l);
          if (isfinite(f->u)) roots(S, g, f->u);
        }
      }
      return;
    }
    case X_FN: break;
    default: return;
  }
  xnode **a = e->args;
  switch (e->fn) {
    case FN_ABS: case FN_SGN: case FN_STP:
      if (depends_on_solution(s, a[0])) add_mode(S, x_fn(p, FN_SGN, 1, a), e);
      else if (x_reads_time(a[0])) roots(S, a[0], 0);
      break;
    case FN_MIN: case FN_MAX:
      for (int i = 1; i < e->nargs; i++) {
        xnode *g = x_sub(p, a[0], a[i]);
        if (depends_on_solution(s, g)) add_mode(S, x_bin(p, X_LT, g, zero), e);
        else if (x_reads_time(g)) roots(S, g, 0);
      }
      break;
    case FN_FLOOR: case FN_CEIL:
      if (depends_on_solution(s, a[0])) add_mode(S, e, e);
      else if (x_reads_time(a[0]) && x_diff_time(p, a[0])->kind == X_NUM) integer_crossings(S, a[0]);
      break;
    case FN_MOD: {
      xnode *q = x_div(p, a[0], a[1]);
      if (depends_on_solution(s, q)) add_mode(S, x_fn(p, FN_FLOOR, 1, &q), e);
      else if (x_reads_time(q) && x_diff_time(p, q)->kind == X_NUM) integer_crossings(S, q);
      break;
    }
    case FN_IF:
      if (depends_on_solution(s, a[0])) add_mode(S, x_bin(p, X_NE, a[0], zero), e);
      else if (x_reads_time(a[0])) roots(S, a[0], 0);
      break;
    case FN_PULSE: {
      int cst = 1;
      for (int i = 1; i < 6; i++) cst &= a[i]->kind == X_NUM;
      if (depends_on_solution(s, a[0]) || !cst) {
        add_mode(S, e, e);
        break;
      }
      double td = a[1]->num, tr = a[2]->num, tw = a[3]->num, tfall = a[4]->num, per = a[5]->num;
      double corner[4] = {0, tr, tr + tw, tr + tw + tfall};
      /* the corners of every period (of the one pulse when per <= 0) until past the run */
      for (int k = 0; k < 1000000; k++) {
        double base = td + k * per;
        for (int j = 0; j < 4; j++) roots(S, a[0], base + corner[j]);
        if (!(per > 0) || base > eval_t(s, a[0], S->tf) + 1) break;
      }
      break;
    }
    case FN_RND: case FN_GAUSS:
      if (a[0]->kind == X_NUM && a[0]->num > 0) {
        double dt = a[0]->num;
        for (double k = ceil(S->t0 / dt); k * dt <= S->tf && k - ceil(S->t0 / dt) < 1e6; k++) add_bp(S, k * dt);
      }
      break;
    default: break;
  }
}

static void scan_node(scanner *S, xnode *e) {
  if (S->seen[e->id]) return;
  S->seen[e->id] = 1;
  for (int i = 0; i < e->nargs; i++) scan_node(S, e->args[i]);
  scan_switch(S, e);
}

static int dbl_cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

/* ---- the integration context ------------------------------------------------------------------- */

typedef struct tctx {
  mp_run *run;
  mp_system *s;
  int n;
  double delta;          /* how far before/after a breakpoint its limits are evaluated */
  double left_t;         /* a residual at exactly this time is the left limit */
  double *r;
  linsolve *ls;          /* the sparse LU of s (another one while a sliding mode is followed) */
} tctx;

static double eval_time(const tctx *c, double t) { return t == c->left_t ? t - c->delta : t; }

static int cb_residual(void *user, double t, const double *x, const double *xd, double *r) {
  tctx *c = user;
  if (c->s->lin) return form_lin_residual(c->s, eval_time(c, t), x, xd, r);
  return form_eval(c->s, eval_time(c, t), x, xd, 0, r, 0, NULL);
}

static int cb_setup(void *user, double t, const double *x, const double *xd, double cj) {
  tctx *c = user;
  if (c->s->lin)
    form_lin_jac(c->s, cj);
  else
    form_eval(c->s, eval_time(c, t), x, xd, cj, c->r, 1, NULL);
  int bad;
  return ls_factor(c->ls, c->s->jac, &bad);
}

static int cb_solve(void *user, double *b) {
  tctx *c = user;
  ls_solve(c->ls, b);
  for (int i = 0; i < c->n; i++)
    if (!isfinite(b[i])) return 1;
  return 0;
}

/* Consistent values at the right limit of t from x0: one implicit Euler step of length h solved
 * for the derivatives y. States keep x0 unless the step moves them (a forced jump). Returns 0,
 * or 1 with *msg. jumped[k] is set for states that jumped. */
/* One implicit Euler step of length h from x0 at t, solved for y: F(t + h, x0 + h*y, y) = 0.
 * Returns 0, or 1 with *msg. */
static int euler_step(tctx *c, double t, double h, const double *x0, double *y, double rtol, double atol,
                      mp_stats *st, char **msg) {
  mp_system *s = c->s;
  int n = c->n;
  double *x = xmalloc(sizeof(double) * (size_t)(n + 1)), *r = xmalloc(sizeof(double) * (size_t)(n + 1));
  memset(y, 0, sizeof(double) * (size_t)n);
  int ok = 0, bad = -1, singular = -2;
  for (int it = 0; it < 30; it++) {
    for (int i = 0; i < n; i++) x[i] = x0[i] + h * y[i];
    if (form_eval(s, t + h, x, y, 1 / h, r, 1, &bad)) break;
    st->newton_iters++;
    st->factorizations++;
    if (ls_factor(c->ls, s->jac, &singular)) break;
    singular = -2;
    ls_solve(c->ls, r);
    double w = 0;
    for (int i = 0; i < n; i++) {
      y[i] -= r[i] / h;
      double e = fabs(r[i]) / (rtol * fabs(x0[i] + h * y[i]) + atol);
      if (!(e <= w)) w = e;
    }
    if (w <= 1e-3) {
      ok = 1;
      break;
    }
  }
  free(x);
  free(r);
  if (ok) return 0;
  strbuf b = {0};
  if (singular > -2) {
    sb_printf(&b, "the equations are singular at time %g (unknown %s): the values cannot be made consistent", t,
              singular >= 0 && singular < n ? s->unk_name[singular] : "?");
  } else if (bad >= 0) {
    strbuf e = {0};
    form_eq_name(s, bad, &e);
    sb_printf(&b, "a value is not finite at time %g in %s: the values cannot be made consistent", t, sb_str(&e));
    sb_free(&e);
  } else {
    sb_printf(&b, "Newton's method did not converge while making the values consistent at time %g", t);
  }
  *msg = sb_take(&b);
  return 1;
}

/* Consistent values at the right limit of t from x0: implicit Euler steps solved for the
 * derivatives y. A state that moves by the same amount over a step a thousand times shorter
 * jumps (the constraints force it: a closing switch, an IC that contradicts a constraint); one
 * whose motion shrinks with the step is continuous and keeps its value. After a jump, a second
 * pass from the jumped states, with the other unknowns back at their values before it, gives
 * the derivatives. Returns 0, or 1 with *msg; jumped[k] (when given) marks states that jumped. */
static int consistent_at(tctx *c, double t, double h, const double *x0, double *xc, double *y,
                         unsigned char *jumped, double rtol, double atol, mp_stats *st, char **msg, int depth) {
  mp_system *s = c->s;
  int n = c->n;
  if (euler_step(c, t, h, x0, y, rtol, atol, st, msg)) return 1;
  double *y2 = NULL;
  if (depth == 0) {
    int any_diff = 0;
    for (int i = 0; i < n && !any_diff; i++) any_diff = s->differential[i];
    if (any_diff) {
      y2 = xmalloc(sizeof(double) * (size_t)(n + 1));
      if (euler_step(c, t, h * 1e-3, x0, y2, rtol, atol, st, msg)) {
        free(y2);
        return 1;
      }
    }
  }
  int any_jump = 0;
  for (int i = 0; i < n; i++) {
    double moved = h * y[i];
    int jump = !s->differential[i];
    if (!jump && y2) {
      double moved2 = h * 1e-3 * y2[i];
      jump = fabs(moved2) > 0.1 * fabs(moved) && fabs(moved) > 1e-15 * (fabs(x0[i]) + 1e-300);
    }
    xc[i] = jump ? x0[i] + moved : x0[i];
    if (s->differential[i] && jump) any_jump = 1;
    if (jumped) jumped[i] = s->differential[i] && jump;
    /* what moved an algebraic unknown or a jumping state is a jump over h, not a derivative */
    if (jump) y[i] = 0;
  }
  free(y2);
  if (any_jump && depth == 0) {
    /* the derivatives after the jump: from the jumped states, with the algebraic unknowns back at
     * their values before it (not at the impulse the first step needed) */
    double *xs = xmalloc(sizeof(double) * (size_t)(n + 1));
    for (int i = 0; i < n; i++) xs[i] = s->differential[i] ? xc[i] : x0[i];
    int rc = consistent_at(c, t, h, xs, xc, y, NULL, rtol, atol, st, msg, 1);
    free(xs);
    return rc;
  }
  return 0;
}

static int consistent(tctx *c, double t, double h, const double *x0, double *xc, double *y, unsigned char *jumped,
                      double rtol, double atol, mp_stats *st, char **msg) {
  return consistent_at(c, t, h, x0, xc, y, jumped, rtol, atol, st, msg, 0);
}

static void add_row(mp_table *t, mp_system *s, item_prog *ip, double time, double teval, const double *x,
                    const double *xd, double *row) {
  items_eval(s, ip, teval, x, xd);
  row[0] = time;
  memcpy(row + 1, ip->out, sizeof(double) * (size_t)ip->n);
  table_add_row(t, row);
}

/* A right-limit row. Evaluated at t, a comparison whose argument is zero there shows its rounded
 * value; a hair (eps) later along the derivative it shows the branch it takes from t on. A column
 * is taken from the later evaluation where it jumped: where its change does not grow with the
 * distance (eps against 2 eps), which continuity would make it do. Elsewhere the value at t
 * itself stays, exact. */
static void add_row_right(mp_table *t, mp_system *s, item_prog *ip, double time, double teval, double eps,
                          const double *x, const double *xd, double *xs, double *row) {
  int n = ip->n;
  double *later = row + 1 + n; /* row has room for 2n + 1 values */
  for (int i = 0; i < s->n; i++) xs[i] = x[i] + 2 * eps * xd[i];
  items_eval(s, ip, teval + 2 * eps, xs, xd);
  memcpy(later, ip->out, sizeof(double) * (size_t)n);
  for (int i = 0; i < s->n; i++) xs[i] = x[i] + eps * xd[i];
  items_eval(s, ip, teval + eps, xs, xd);
  memcpy(row + 1, ip->out, sizeof(double) * (size_t)n);
  items_eval(s, ip, teval, x, xd);
  row[0] = time;
  for (int i = 0; i < n; i++) {
    double a = ip->out[i], d1 = fabs(row[1 + i] - a), d2 = fabs(later[i] - a);
    if (!(d1 > 0 && d2 < 1.5 * d1)) row[1 + i] = a;
  }
  table_add_row(t, row);
}

static const char *bdf_reason(int st) {
  switch (st) {
    case BDF_TOO_SMALL: return "the step size fell below hmin";
    case BDF_CONV_FAIL: return "Newton's method failed repeatedly";
    case BDF_SETUP_FAIL: return "the Jacobian matrix is singular";
    case BDF_RES_FAIL: return "the equations could not be evaluated (a value is not finite)";
    case BDF_ERR_FAIL: return "the local error test failed repeatedly (ten times in a row, or at the smallest step)";
    default: return "the integration failed";
  }
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* ---- state events --------------------------------------------------------------------------------- */

/* The piecewise-constant "modes" of the model (comparison results, signs, floor values, which
 * side of a table corner an argument is on) change exactly where an expression jumps or kinks.
 * After each step their values at its end are compared with those at its start (and at its
 * midpoint, for a double crossing); a change is located by bisection on the interpolating
 * polynomial to 1e-12 of the run, the step is cut there and the integration restarts. */
typedef struct events {
  item_prog *prog;
  int n;                 /* modes; slot n of the mode vectors watches a sliding mode's sigma */
  double *at_start;      /* modes at the start of the current step (right limits after events) */
  double *probe;
  double *xs, *xds;
  double *window_t;      /* chattering guard: start of each mode's event window */
  int *window_n;         /* events of the mode in its window */
  unsigned char *held;   /* mode held: its changes are not located until it is stable */
  int last_held;         /* the mode the chattering guard held last, -1 none (for messages) */
  double *at_end, end_t; /* the modes at the end of the last step ev_locate looked at, and its time */
  unsigned char *warned;
  double tol;
  /* while sliding modes are followed: the modes that jump with their switching functions (their
   * values there mean nothing: masked), and the sigmas (unknowns sl_n .. sl_n + sl_k - 1) with
   * which of them are free */
  const unsigned char *masked;
  unsigned char *nomask;
  int sl_n, sl_k;
  const unsigned char *sl_free;
} events;

/* Slot n of the modes: 0 while every free sigma is inside [-1, 1] (or no sliding mode is
 * followed), +-(i + 1) when sigma i is beyond either end: its equivalent value would exceed what
 * the branches give, and the solution leaves that surface on that side. */
static double ev_slide_slot(const events *E, const double *x) {
  for (int i = 0; i < E->sl_k; i++)
    if (E->sl_free[i]) {
      double sg = x[E->sl_n + i];
      if (sg > 1) return i + 1;
      if (sg < -1) return -(i + 1);
    }
  return 0;
}

/* Modes come from the residuals, which read only unknowns and their derivatives: no output
 * definitions to evaluate first. */
static void ev_modes(mp_system *s, events *E, double t, const double *x, const double *xd, double *out) {
  form_set(s, t, x, xd);
  s->vals[s->src_var] = 1;
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  xprog_eval(E->prog->prog, &ev, out);
  out[E->n] = ev_slide_slot(E, x);
}

/* The modes at t inside the last step, interpolating only the unknowns they read. */
static void ev_modes_at(mp_system *s, events *E, const bdf *b, double t, double *out) {
  const item_prog *ip = E->prog;
  if (ip->nread < 0 || E->sl_k > 0) { /* sliding: the slot reads the sigmas too */
    bdf_interp(b, t, E->xs, E->xds);
    ev_modes(s, E, t, E->xs, E->xds, out);
    return;
  }
  bdf_interp_some(b, t, ip->read, ip->nread, E->xs, E->xds);
  for (int k = 0; k < ip->nread; k++) {
    int i = ip->read[k];
    s->vals[s->unk_var[i]] = E->xs[i];
    if (s->unk_dvar[i] >= 0) s->vals[s->unk_dvar[i]] = E->xds[i];
  }
  s->vals[s->src_var] = 1;
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  xprog_eval(ip->prog, &ev, out);
  out[E->n] = 0; /* not sliding: ev_slide_slot */
}

/* The first mode that is neither held nor masked and differs between a and b (n: the sliding
 * slot), or -1. */
static int ev_differs(const events *E, const double *a, const double *b) {
  for (int k = 0; k <= E->n; k++)
    if (!E->held[k] && !E->masked[k] && a[k] != b[k] && !(isnan(a[k]) && isnan(b[k]))) return k;
  return -1;
}

/* Looks for a mode change in (ta, tb]; on success [*lo, *hi] brackets the first one. */
static int ev_locate(mp_system *s, events *E, const bdf *b, double ta, double tb, double *lo, double *hi) {
  ev_modes_at(s, E, b, tb, E->probe);
  memcpy(E->at_end, E->probe, sizeof(double) * (size_t)(E->n + 1)); /* for ev_accept */
  E->end_t = tb;
  double end = tb;
  if (ev_differs(E, E->at_start, E->probe) < 0) {
    /* a change and its undoing inside one step: look between */
    end = NAN;
    for (int k = 1; k <= 1 && isnan(end); k++) {
      double tm = ta + (tb - ta) * k / 2;
      ev_modes_at(s, E, b, tm, E->probe);
      if (ev_differs(E, E->at_start, E->probe) >= 0) end = tm;
    }
    if (isnan(end)) return 0;
  }
  double l = ta, h = end;
  while (h - l > E->tol) {
    double mid = 0.5 * (l + h);
    if (mid <= l || mid >= h) break;
    ev_modes_at(s, E, b, mid, E->probe);
    if (ev_differs(E, E->at_start, E->probe) >= 0) h = mid;
    else l = mid;
  }
  *lo = l;
  *hi = h;
  return 1;
}

/* After an event: the modes of the right limit, and the chattering guard. Returns the index
 * of a mode that has just been put on hold (to warn about), or -1. */
static int ev_restart(mp_system *s, events *E, int na, int cause, double te, const double *xc, const double *y,
                      double h, double T) {
  double *prev = E->probe;
  memcpy(prev, E->at_start, sizeof(double) * (size_t)(E->n + 1));
  /* a hair after the event, on the integration's own path: the new branch (na unknowns: those of
   * the system integrated, an augmented one while sliding) */
  for (int i = 0; i < na; i++) E->xs[i] = xc[i] + h * y[i];
  ev_modes(s, E, te + h, E->xs, y, E->at_start);
  int newly_held = -1;
  for (int k = 0; k < E->n; k++) {
    /* the mode that caused the event counts even when its new branch turns it straight back (the
     * right limit equal to the left one: x' = 0.5 - floor(x) at x = 1 has no consistent side,
     * and each event would move the run on by a few picoseconds) */
    if ((E->at_start[k] == prev[k] && k != cause) || E->masked[k]) continue;
    if (!(te - E->window_t[k] <= 1e-9 * T)) {
      E->window_t[k] = te;
      E->window_n[k] = 0;
    }
    if (++E->window_n[k] > 10 && !E->held[k]) {
      E->held[k] = 1;
      E->last_held = k;
      if (!E->warned[k]) {
        E->warned[k] = 1;
        newly_held = k;
      }
    }
  }
  return newly_held;
}

/* Where will a mode change next? The interpolating polynomial extrapolated over the next step or
 * two brackets the first change [*lo, *hi]. The step is then cut to land on *lo, just before it:
 * a step across a closing switch or a stiff corner cannot pass the error test however little it
 * straddles it, so the integration stops short of the switching point and restarts beyond it.
 * Returns 1 when a change is expected before tlimit. */
static int ev_predict(mp_system *s, events *E, const bdf *b, double t, double h, double tlimit, double *lo,
                      double *hi) {
  if (!(h > 0)) return 0;
  double tp = t + 2 * h;
  if (tp > tlimit) tp = tlimit;
  ev_modes_at(s, E, b, tp, E->probe);
  if (ev_differs(E, E->at_start, E->probe) < 0) return 0;
  double l = t, u = tp;
  /* a guess to land on needs only a few digits relative to how far away it is: each landing
   * brings the next extrapolation closer, until the switching point is within tolerance */
  for (int k = 0; k < 80 && u - l > E->tol && u - l > 1e-3 * (u - t); k++) {
    double mid = 0.5 * (l + u);
    if (mid <= l || mid >= u) break;
    ev_modes_at(s, E, b, mid, E->probe);
    if (ev_differs(E, E->at_start, E->probe) >= 0) u = mid;
    else l = mid;
  }
  *lo = l;
  *hi = u;
  return 1;
}

/* After a step without an event: the modes at its end start the next; a held mode whose value
 * stayed the same over the whole step is released. */
static void ev_accept(mp_system *s, events *E, const bdf *b, double ta, double tb) {
  if (E->end_t == tb) /* ev_locate evaluated them on this very step */
    memcpy(E->probe, E->at_end, sizeof(double) * (size_t)(E->n + 1));
  else
    ev_modes_at(s, E, b, tb, E->probe);
  for (int k = 0; k < E->n; k++) {
    if (!E->held[k] || E->masked[k]) continue;
    int stable = E->probe[k] == E->at_start[k];
    for (int j = 1; j <= 3 && stable; j++) {
      bdf_interp(b, ta + (tb - ta) * j / 4, E->xs, E->xds);
      ev_modes(s, E, ta + (tb - ta) * j / 4, E->xs, E->xds, E->prog->out);
      stable = E->prog->out[k] == E->at_start[k];
    }
    if (stable) E->held[k] = 0;
  }
  memcpy(E->at_start, E->probe, sizeof(double) * (size_t)(E->n + 1));
}

/* ---- the history, for delay(x, tau) -------------------------------------------------------------- */

/* The solution at the end of every accepted step (and both limits at events); values in between
 * come from the cubic Hermite interpolant of x and x', past the last point from the integrator's
 * polynomial, before t0 from the start. */
typedef struct history {
  mp_system *s;
  const bdf *b;
  int n;
  dvec t, x, xd;
  double *xs, *xds;
  double *vals[4];     /* value arrays, one per nesting depth of delay() */
  int depth;
} history;

static void hist_add(history *H, double t, const double *x, const double *xd) {
  vec_push(H->t, t);
  for (int i = 0; i < H->n; i++) {
    vec_push(H->x, x[i]);
    vec_push(H->xd, xd ? xd[i] : 0);
  }
}

static void hist_state(history *H, double tp) {
  int m = H->t.n, n = H->n;
  if (m == 0) return;
  if (tp <= H->t.v[0]) {
    memcpy(H->xs, H->x.v, sizeof(double) * (size_t)n);
    memcpy(H->xds, H->xd.v, sizeof(double) * (size_t)n);
    return;
  }
  if (tp > H->t.v[m - 1] && H->b) {
    bdf_interp(H->b, tp, H->xs, H->xds);
    return;
  }
  int lo = 0, hi = m - 1; /* the last point at or before tp */
  while (hi - lo > 1) {
    int mid = (lo + hi) / 2;
    if (H->t.v[mid] <= tp) lo = mid;
    else hi = mid;
  }
  if (H->t.v[hi] <= tp) lo = hi;
  if (lo == m - 1 || H->t.v[lo + 1] == H->t.v[lo]) {
    memcpy(H->xs, H->x.v + (size_t)lo * n, sizeof(double) * (size_t)n);
    memcpy(H->xds, H->xd.v + (size_t)lo * n, sizeof(double) * (size_t)n);
    return;
  }
  double t0 = H->t.v[lo], h = H->t.v[lo + 1] - t0, u = (tp - t0) / h;
  double h00 = (1 + 2 * u) * (1 - u) * (1 - u), h10 = u * (1 - u) * (1 - u), h01 = u * u * (3 - 2 * u),
         h11 = u * u * (u - 1);
  const double *x0 = H->x.v + (size_t)lo * n, *x1 = x0 + n, *d0 = H->xd.v + (size_t)lo * n, *d1 = d0 + n;
  for (int i = 0; i < n; i++) {
    H->xs[i] = h00 * x0[i] + h10 * h * d0[i] + h01 * x1[i] + h11 * h * d1[i];
    H->xds[i] = ((6 * u * u - 6 * u) * (x0[i] - x1[i])) / h + (3 * u * u - 4 * u + 1) * d0[i] + (3 * u * u - 2 * u) * d1[i];
  }
}

static double hist_delay(void *user, const xnode *x, double tp) {
  history *H = user;
  mp_system *s = H->s;
  if (H->depth >= 4) return NAN;
  double *v = H->vals[H->depth];
  memcpy(v, s->vals, sizeof(double) * (size_t)s->nvars);
  hist_state(H, tp);
  for (int k = 0; k < s->n; k++) {
    v[s->unk_var[k]] = H->xs[k];
    if (s->unk_dvar[k] >= 0) v[s->unk_dvar[k]] = H->xds[k];
  }
  H->depth++;
  xeval ev = {v, tp, hist_delay, H};
  double r = x_eval(s->pool, (xnode *)x, &ev);
  H->depth--;
  return r;
}

static int has_delay(const xnode *e, unsigned char *seen) {
  if (seen[e->id]) return 0;
  seen[e->id] = 1;
  if (e->kind == X_FN && e->fn == FN_DELAY) return 1;
  for (int i = 0; i < e->nargs; i++)
    if (has_delay(e->args[i], seen)) return 1;
  return 0;
}

/* ---- Fourier analysis (analyses.md 2, FOURIER) ------------------------------------------------- */

/* Samples of the FOURIER items at ts + j*T/N, j = 0..N-1, taken from the interpolant as the run
 * passes them (right limits at events). */
typedef struct fourier {
  item_prog *ip;
  int N, nh;
  double ts, T;
  int next;            /* the next sample to take */
  double *f;           /* ip->n x N samples */
} fourier;

static double four_time(const fourier *F, int j) { return F->ts + F->T * j / F->N; }

static void four_take(mp_system *s, fourier *F, double t, const double *x, const double *xd) {
  items_eval(s, F->ip, t, x, xd);
  for (int i = 0; i < F->ip->n; i++) F->f[(size_t)i * (size_t)F->N + (size_t)F->next] = F->ip->out[i];
  F->next++;
}

/* The coefficients: f ~ A0 + sum Ak cos(2 pi k (t - ts)/T + phik); rows h, freq, |item|, arg(item). */
static void four_finish(const fourier *F, mp_table *four) {
  int ni = F->ip->n, N = F->N;
  double *row = xcalloc((size_t)(2 + 2 * ni), sizeof(double));
  double *amp = xcalloc((size_t)(ni * (F->nh + 1) + 1), sizeof(double));
  for (int k = 0; k <= F->nh; k++) {
    row[0] = k;
    row[1] = k / F->T;
    for (int i = 0; i < ni; i++) {
      const double *f = F->f + (size_t)i * (size_t)N;
      double re = 0, im = 0;
      for (int j = 0; j < N; j++) {
        /* the angle reduced exactly: (k*j mod N) / N */
        double ang = 2 * 3.14159265358979323846 * (double)(((long long)k * j) % N) / N;
        re += f[j] * cos(ang);
        im -= f[j] * sin(ang);
      }
      re /= N;
      im /= N;
      double a = k == 0 ? re : 2 * hypot(re, im);
      double ph = k == 0 ? 0 : atan2(im, re) * 180 / 3.14159265358979323846;
      amp[i * (F->nh + 1) + k] = a;
      row[2 + 2 * i] = a;
      row[3 + 2 * i] = ph;
    }
    table_add_row(four, row);
  }
  /* THD = sqrt(A2^2 + ... + An^2) / A1 */
  row[0] = NAN;
  row[1] = NAN;
  for (int i = 0; i < ni; i++) {
    double sum = 0;
    for (int k = 2; k <= F->nh; k++) sum += amp[i * (F->nh + 1) + k] * amp[i * (F->nh + 1) + k];
    double a1 = F->nh >= 1 ? amp[i * (F->nh + 1) + 1] : 0;
    row[2 + 2 * i] = a1 > 0 ? sqrt(sum) / a1 : NAN;
    row[3 + 2 * i] = NAN;
  }
  table_add_row(four, row);
  free(row);
  free(amp);
}

/* "section 3", or "section 3 (F0 = 2.5)" in one run of a SWEEP: where a message comes from. */
static const char *where(const mp_run *run, const m_section *sec, char *buf, size_t n) {
  if (run->sweep_name)
    snprintf(buf, n, "section %d (%s = %g)", sec->index, run->sweep_name, run->sweep_value);
  else
    snprintf(buf, n, "section %d", sec->index);
  return buf;
}

/* ---- sliding modes (slide.h) ------------------------------------------------------------------------ */

/* A switching function the run met with no consistent branch on either side. */
typedef struct slide_fn {
  xnode *g;
  int ok;                 /* something in the model jumps with its sign: a sliding mode can be followed */
  unsigned char *mask;    /* per mode slot (n + 1): the mode jumps with the sign of g */
  char *text;             /* the discontinuous expression as written, for messages */
  int warned, nends;
} slide_fn;

/* The augmented system of the switching functions followed at the same time (built once per set). */
typedef struct slide_set {
  int k, fn[SLIDE_MAX];   /* indices into slider.fns, ascending; the sigma of fn[i] is unknown n + i */
  slide_sys *sys;
  bdf *b;                 /* its integrator */
  unsigned char *mask;    /* the union of the members' masks */
  unsigned char *errmask; /* the unknowns in the local error test: the states, and the sigmas */
  long used;              /* when it was last asked for (slider.clock), for the cache */
} slide_set;

/* What the run follows: the original system (cur = -1) or the augmented system of a set. A member
 * slides (sigma free, g = 0) or, right after leaving its surface, has its branch held (sigma =
 * side) until g is on that side; then it leaves the set. */
typedef struct slider {
  VEC(slide_fn) fns;
  VEC(slide_set) sets;  /* a cache of at most SLIDE_SETS: many contacts stick in many combinations */
  int cur;
  unsigned char free_[SLIDE_MAX];
  double side[SLIDE_MAX];
  int cap;              /* set systems kept at once; the one asked for least recently (never the
                         * one followed) makes room for a new one */
  long clock;
  long steps, rejected, newton, residuals, lus; /* the statistics of sets dropped from the cache */
} slider;

static void slide_set_free(slider *SL, slide_set *e) {
  const bdf_stats *bs = bdf_get_stats(e->b);
  SL->steps += bs->steps;
  SL->rejected += bs->rejected;
  SL->newton += bs->newton_iters;
  SL->residuals += bs->residuals;
  SL->lus += ls_factor_count(e->sys->ls) + ls_refactor_count(e->sys->ls);
  bdf_free(e->b);
  slide_free(e->sys);
  free(e->mask);
  free(e->errmask);
}

/* The entry of the switching function of mode k, made on first use; -1 when the mode cannot
 * slide. */
static int slider_fn(slider *SL, mp_system *s, const events *E, const scanner *S, int k) {
  xpool *p = s->pool;
  xnode *g = slide_switching_fn(p, S->modes.v[k]);
  if (!g) return -1;
  for (int i = 0; i < SL->fns.n; i++)
    if (SL->fns.v[i].g == g) return SL->fns.v[i].ok ? i : -1;
  slide_fn f;
  memset(&f, 0, sizeof f);
  f.g = g;
  f.ok = slide_affects(s, g);
  strbuf sb = {0};
  x_print(p, S->mode_src.v[k], &sb, model_xname, (void *)s->m);
  f.text = sb_take(&sb);
  if (f.ok) {
    f.mask = xcalloc((size_t)E->n + 1, 1);
    int nmemo = xpool_count(p);
    xnode **memo = xcalloc((size_t)nmemo + 1, sizeof(xnode *));
    xnode *sigma = x_var(p, s->nvars);
    for (int j = 0; j < E->n; j++) f.mask[j] = slide_subst(p, S->modes.v[j], g, sigma, memo, nmemo) != S->modes.v[j];
    free(memo);
  }
  vec_push(SL->fns, f);
  return f.ok ? SL->fns.n - 1 : -1;
}

/* The set of switching functions fn[0..k) (ascending), built on first use. */
static int slider_set(slider *SL, mp_system *s, const events *E, tctx *c, const bdf_opts *bo, const int *fn, int k) {
  SL->clock++;
  for (int i = 0; i < SL->sets.n; i++)
    if (SL->sets.v[i].k == k && memcmp(SL->sets.v[i].fn, fn, sizeof(int) * (size_t)k) == 0) {
      SL->sets.v[i].used = SL->clock;
      return i;
    }
  int slot = -1;
  if (SL->sets.n >= SL->cap) {
    for (int i = 0; i < SL->sets.n; i++)
      if (i != SL->cur && (slot < 0 || SL->sets.v[i].used < SL->sets.v[slot].used)) slot = i;
    slide_set_free(SL, &SL->sets.v[slot]);
  }
  slide_set e;
  memset(&e, 0, sizeof e);
  e.k = k;
  e.used = SL->clock;
  xnode *g[SLIDE_MAX] = {0};
  for (int i = 0; i < k; i++) {
    e.fn[i] = fn[i];
    g[i] = SL->fns.v[fn[i]].g;
  }
  e.sys = slide_build(s, g, k);
  mp_system *a = e.sys->a;
  /* the sigmas take part in the error test: algebraic, but they are what a friction force or a
   * relay output shows while the states sit still, and their interpolant between steps must be
   * as good as the states'. When g is a state (a velocity), sigma is an index-2 unknown whose
   * error estimate can grow like 1/h^2 as the step shrinks (a sliding phase in which the states
   * move: two bodies rubbing, a relay loop): then the test fails at any step, and the run takes
   * the sigmas out of it for this set (slider_relax) and goes on with the states' test alone. */
  e.errmask = xmalloc((size_t)a->n);
  memcpy(e.errmask, a->differential, (size_t)a->n);
  for (int i = 0; i < k; i++) e.errmask[s->n + i] = 1;
  bdf_problem bp = {a->n, c, cb_residual, cb_setup, cb_solve, e.errmask};
  e.b = bdf_new(&bp, bo);
  e.mask = xcalloc((size_t)E->n + 1, 1);
  for (int i = 0; i < k; i++)
    for (int j = 0; j < E->n; j++) e.mask[j] |= SL->fns.v[fn[i]].mask[j];
  if (slot >= 0) {
    SL->sets.v[slot] = e;
    return slot;
  }
  vec_push(SL->sets, e);
  return SL->sets.n - 1;
}

/* The set followed failed the error test on its sigmas (see slider_set): they leave the test for
 * the rest of the run. Returns 0 when they had left it already. */
static int slider_relax(slider *SL, int n) {
  slide_set *e = &SL->sets.v[SL->cur];
  int changed = 0;
  for (int i = 0; i < e->k; i++) {
    changed |= e->errmask[n + i];
    e->errmask[n + i] = 0;
  }
  if (changed) bdf_set_err_mask(e->b, e->errmask);
  return changed;
}

/* Points the run (its context c, the event watch E) at what SL follows. */
static void slider_apply(slider *SL, tctx *c, events *E, mp_system *s, linsolve *ls) {
  if (SL->cur < 0) {
    c->s = s;
    c->n = s->n;
    c->ls = ls;
    E->sl_k = 0;
    E->masked = E->nomask;
    return;
  }
  slide_set *e = &SL->sets.v[SL->cur];
  mp_system *a = e->sys->a;
  for (int i = 0; i < e->k; i++) {
    a->vals[e->sys->var_w[i]] = SL->free_[i] ? 1 : 0;
    a->vals[e->sys->var_sb[i]] = SL->free_[i] ? 0 : SL->side[i];
  }
  a->delay = s->delay;
  a->delay_user = s->delay_user;
  c->s = a;
  c->n = a->n;
  c->ls = e->sys->ls;
  E->sl_n = s->n;
  E->sl_k = e->k;
  E->sl_free = SL->free_;
  E->masked = e->mask;
}

/* Makes set `to` (-1: none) the one followed, its members in the states fr and sd, and moves the
 * sigmas of x and xd (NULL: none) from their places in the current layout to those in the new
 * one; a new member's sigma starts at 0 when free, at its side when held, with rate 0. */
static void slider_switch(slider *SL, int to, const unsigned char *fr, const double *sd, int n, double *x, double *xd) {
  double ox[SLIDE_MAX], oxd[SLIDE_MAX];
  int ok_ = SL->cur >= 0 ? SL->sets.v[SL->cur].k : 0, ofn[SLIDE_MAX];
  for (int i = 0; i < ok_; i++) {
    ofn[i] = SL->sets.v[SL->cur].fn[i];
    ox[i] = x[n + i];
    oxd[i] = xd ? xd[n + i] : 0;
  }
  int k = to >= 0 ? SL->sets.v[to].k : 0;
  unsigned char nf[SLIDE_MAX];
  double ns[SLIDE_MAX];
  for (int i = 0; i < k; i++) {
    nf[i] = fr[i];
    ns[i] = sd[i];
  }
  for (int i = 0; i < k; i++) {
    int f = SL->sets.v[to].fn[i], j = 0;
    while (j < ok_ && ofn[j] != f) j++;
    x[n + i] = j < ok_ ? ox[j] : nf[i] ? 0 : ns[i];
    if (xd) xd[n + i] = j < ok_ ? oxd[j] : 0;
  }
  SL->cur = to;
  for (int i = 0; i < k; i++) {
    SL->free_[i] = nf[i];
    SL->side[i] = ns[i];
  }
}

/* Whether any member slides (its sigma free). */
static int slider_any_free(const slider *SL) {
  if (SL->cur < 0) return 0;
  for (int i = 0; i < SL->sets.v[SL->cur].k; i++)
    if (SL->free_[i]) return 1;
  return 0;
}

/* The table's record of a sliding mode: opened on entry, closed on exit. */
static void slide_record_open(mp_table *tab, const slide_fn *f, double t) {
  mp_slide r = {xstrdup(f->text), t, NAN, 0, 0};
  vec_push(tab->slides, r);
}

static void slide_record_close(mp_table *tab, const slide_fn *f, double t) {
  for (int i = tab->slides.n - 1; i >= 0; i--)
    if (isnan(tab->slides.v[i].to) && strcmp(tab->slides.v[i].text, f->text) == 0) {
      tab->slides.v[i].to = t;
      return;
    }
}

/* Enters the sliding modes on the switching functions of modes ks[0..nk) at time t from x0 (in
 * the layout of what is followed now), adding them to the set followed: consistent values of the
 * new set's system into xc, y. Modes whose function is followed already are skipped. Returns how
 * many switching functions were added (their entries in added[]), or with *why (and what was
 * followed before restored) -2 when the new set's system has no consistent values, -1 when the
 * modes cannot be followed for another reason. */
static int slider_enter(slider *SL, mp_run *run, const m_section *sec, mp_system *s, events *E, const scanner *S,
                        const int *ks, int nk, tctx *c, const bdf_opts *bo, double t, double h, double *x0,
                        double *xc, double *y, double rtol, double atol, mp_stats *st, const char **why, double *sig,
                        int *added) {
  int n = s->n, cur = SL->cur, kc = cur >= 0 ? SL->sets.v[cur].k : 0;
  int na = 0;
  for (int j = 0; j < nk; j++) {
    int fi = slider_fn(SL, s, E, S, ks[j]);
    if (fi < 0) {
      if (j == 0) {
        *why = "the expression is not one whose two branches can be combined";
        return -1;
      }
      continue;
    }
    int dup = 0;
    for (int i = 0; i < kc && !dup; i++) dup = SL->sets.v[cur].fn[i] == fi;
    for (int i = 0; i < na && !dup; i++) dup = added[i] == fi;
    if (dup) continue;
    if (kc + na >= SLIDE_MAX) {
      *why = SLIDE_MAX_TEXT " sliding modes are followed already (the most at one time)";
      return -1;
    }
    added[na++] = fi;
  }
  if (na == 0) {
    *why = "its switching function is followed already";
    return -1;
  }
  /* the members, ascending: those followed (in their states) and the new ones (free) */
  int fn[SLIDE_MAX], kn = 0;
  unsigned char fr[SLIDE_MAX], ofr[SLIDE_MAX];
  double sd[SLIDE_MAX], osd[SLIDE_MAX];
  for (int i = 0; i < kc; i++) {
    ofr[i] = SL->free_[i];
    osd[i] = SL->side[i];
    fn[kn] = SL->sets.v[cur].fn[i];
    fr[kn] = SL->free_[i];
    sd[kn++] = SL->side[i];
  }
  for (int j = 0; j < na; j++) {
    int i = kn++;
    while (i > 0 && fn[i - 1] > added[j]) {
      fn[i] = fn[i - 1];
      fr[i] = fr[i - 1];
      sd[i] = sd[i - 1];
      i--;
    }
    fn[i] = added[j];
    fr[i] = 1;
    sd[i] = 0;
  }
  int to = slider_set(SL, s, E, c, bo, fn, kn);
  slider_switch(SL, to, fr, sd, n, x0, NULL);
  slider_apply(SL, c, E, s, run->ls);
  char *m2 = NULL;
  int rc = consistent(c, t, h, x0, xc, y, NULL, rtol, atol, st, &m2);
  free(m2);
  double worst = 0;
  for (int i = 0; i < kn && !rc; i++)
    for (int j = 0; j < na; j++)
      if (fn[i] == added[j] && !(fabs(xc[n + i]) <= fabs(worst))) worst = xc[n + i];
  if (rc || !(fabs(worst) <= 1 + 1e-6)) {
    *why = rc ? "the sliding system has no consistent values either" : "its equivalent value lies outside [-1, 1]";
    *sig = rc ? NAN : worst;
    slider_switch(SL, cur, ofr, osd, n, x0, NULL);
    slider_apply(SL, c, E, s, run->ls);
    return rc ? -2 : -1;
  }
  for (int j = 0; j < na; j++) {
    slide_fn *f = &SL->fns.v[added[j]];
    if (!f->warned && !run->quiet) {
      strbuf gs = {0};
      x_print(s->pool, f->g, &gs, model_xname, (void *)s->m);
      mp_loc none = {NULL, 0, 0};
      char wb[160];
      diag_warning(run->d, none, "%s: sliding mode from time %.10g: '%s' has no consistent branch on either "
                   "side of %s = 0 (the dynamics push the solution back from both sides); the run follows the surface "
                   "with its equivalent (Filippov) value", where(run, sec, wb, sizeof wb), t, f->text, sb_str(&gs));
      sb_free(&gs);
    }
    f->warned = 1;
  }
  return na;
}

/* The modes whose switching function is 0 (to atol) at (t, x, xd), after `first` when first >= 0:
 * the candidates for sliding modes that begin together. Returns how many (at most SLIDE_MAX). */
static int slider_zero_modes(mp_system *s, const events *E, const scanner *S, double t, const double *x,
                             const double *xd, double atol, int first, int *ks) {
  int nk = 0;
  if (first >= 0) ks[nk++] = first;
  form_set(s, t, x, xd);
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  for (int k = 0; k < E->n && nk < SLIDE_MAX; k++) {
    if (k == first || E->masked[k]) continue;
    xnode *g = slide_switching_fn(s->pool, S->modes.v[k]);
    if (g && fabs(x_eval(s->pool, g, &ev)) <= atol) ks[nk++] = k;
  }
  return nk;
}

/* Member i of the set followed leaves it (its branch was held and g is now on that side): the
 * set without it, or the original system. x, xd (the solution in the current layout) are moved
 * to the new one. Returns the integrator of what is followed now. */
static bdf *slider_leave(slider *SL, int i, mp_system *s, const events *E, tctx *c, const bdf_opts *bo, bdf *b_main,
                         double *x, double *xd) {
  const slide_set *e = &SL->sets.v[SL->cur];
  int fn[SLIDE_MAX], kn = 0;
  unsigned char fr[SLIDE_MAX];
  double sd[SLIDE_MAX];
  for (int j = 0; j < e->k; j++)
    if (j != i) {
      fn[kn] = e->fn[j];
      fr[kn] = SL->free_[j];
      sd[kn++] = SL->side[j];
    }
  int to = kn ? slider_set(SL, s, E, c, bo, fn, kn) : -1;
  slider_switch(SL, to, fr, sd, s->n, x, xd);
  return to >= 0 ? SL->sets.v[to].b : b_main;
}

/* The value and rate of the free sigmas at the start of a sliding phase. consistent() gives
 * algebraic unknowns their value at t + h and no derivative, but the sigmas are in the error
 * test, and a start that is off by h*sigma' or assumes sigma constant fails the test until the
 * step is tiny; an implicit Euler step of 1000 h from the consistent values gives their slopes
 * to a few digits, all the predictor needs, and with them the values at t. */
static void slider_rate(const slider *SL, tctx *c, int n, double t, double h, double *xc, double *y, double rtol,
                        double atol, mp_stats *st) {
  int na = c->n;
  double *y2 = xmalloc(sizeof(double) * (size_t)(na + 1));
  char *m2 = NULL;
  if (!euler_step(c, t, 1e3 * h, xc, y2, rtol, atol, st, &m2))
    for (int i = n; i < na; i++)
      if (SL->free_[i - n]) {
        y[i] = y2[i];
        xc[i] -= h * y2[i];
      }
  free(m2);
  free(y2);
}

/* Member i's sliding mode ends (its sigma reached side): its branch is held from here. The note
 * says so the first five times per switching function. */
static void slider_end(slider *SL, int i, double value, mp_run *run, const m_section *sec, mp_table *tab, double t) {
  slide_fn *f = &SL->fns.v[SL->sets.v[SL->cur].fn[i]];
  double side = value > 0 ? 1 : -1;
  SL->free_[i] = 0;
  SL->side[i] = side;
  slide_record_close(tab, f, t);
  if (run->quiet || ++f->nends > 5) return;
  mp_loc none = {NULL, 0, 0};
  char why[80];
  if (fabs(value) <= 1 + 1e-9)
    snprintf(why, sizeof why, "its equivalent value reached %g", side);
  else
    snprintf(why, sizeof why, "its equivalent value would be %.6g, beyond [-1, 1]", value);
  char wb[160];
  diag_note(run->d, none, "%s: the sliding mode on '%s' ends at time %.10g (%s)%s", where(run, sec, wb, sizeof wb),
            f->text, t, why, f->nends == 5 ? "; further ends of it are not noted" : "");
}

/* Ends, one at a time, the sliding modes of the set followed whose sigma in the consistent values
 * xc lies beyond [-1, 1] (the force needed to stay on the surface exceeds what the branches give:
 * a force step, or a neighbour that just stuck and pushes), making the values consistent again
 * from x0 (the current layout) after each. Returns consistent()'s status: 0, or 1 with *msg. */
static int slider_settle(slider *SL, int n, mp_run *run, const m_section *sec, mp_table *tab, tctx *c, events *E,
                         mp_system *s, double t, double h, double *x0, double *xc, double *y, double rtol,
                         double atol, mp_stats *st, char **msg) {
  for (int pass = 0; SL->cur >= 0 && pass < SLIDE_MAX; pass++) {
    int i = -1;
    for (int j = 0; j < SL->sets.v[SL->cur].k && i < 0; j++)
      if (SL->free_[j] && !(fabs(xc[n + j]) <= 1 + 1e-9)) i = j;
    if (i < 0) return 0;
    double side = xc[n + i] > 0 ? 1 : -1;
    slider_end(SL, i, xc[n + i], run, sec, tab, t);
    slider_apply(SL, c, E, s, run->ls);
    x0[n + i] = side;
    if (consistent(c, t, h, x0, xc, y, NULL, rtol, atol, st, msg)) return 1;
  }
  return 0;
}

int tran_run(mp_run *run, const m_section *sec, item_prog *ip, mp_table *tab, item_prog *fip, mp_table *four) {
  double wall0 = now_s();
  mp_system *s = run->s;
  int n = s->n;
  double t0 = sec->t0, tf = sec->tf, T = tf - t0;
  double rtol = sec->opt_set[OPT_RTOL] ? sec->opt[OPT_RTOL] : run->rtol > 0 ? run->rtol : 1e-6;
  double atol = sec->opt_set[OPT_ATOL] ? sec->opt[OPT_ATOL] : run->atol > 0 ? run->atol : 1e-9;
  long maxsteps = sec->opt_set[OPT_MAXSTEPS] ? (long)sec->opt[OPT_MAXSTEPS] : 10000000L;
  mp_stats *st = &tab->stats;
  tctx c = {run, s, n, fmax(1e-13 * T, 8e-16 * fmax(fabs(t0), fabs(tf))), NAN, NULL, run->ls};
  form_lin_prepare(s); /* a linear system evaluates its residual as a sparse product */
  /* up to n + SLIDE_MAX unknowns while sliding modes are followed (the first n are the original ones) */
  size_t nx = (size_t)n + SLIDE_MAX + 1;
  c.r = xcalloc(nx, sizeof(double));
  double *x0 = xcalloc(nx, sizeof(double)), *xc = xcalloc(nx, sizeof(double));
  double *y = xcalloc(nx, sizeof(double)), *xi = xcalloc(nx, sizeof(double));
  double *xdi = xcalloc(nx, sizeof(double)), *row = xcalloc((size_t)(2 * ip->n) + 2, sizeof(double));
  unsigned char *given = xcalloc((size_t)n + 1, 1), *jumped = xcalloc((size_t)n + 1, 1);
  char *msg = NULL;
  int status = 0;
  bdf *b = NULL, *b_main = NULL;
  slider SL;
  memset(&SL, 0, sizeof SL);
  SL.cur = -1;
  SL.cap = run->slide_sets > 1 ? run->slide_sets : 32;
  item_prog *modes = NULL;
  events EV;
  memset(&EV, 0, sizeof EV);
  fourier F;
  memset(&F, 0, sizeof F);
  history H;
  memset(&H, 0, sizeof H);
  dvec bps = {0};
  scanner S = {s, t0, tf, NULL, &bps, {0}, {0}};

  /* the start: DC, then the initial conditions */
  if (sec->dc) {
    if (dc_solve(run, t0, x0, st, &msg)) {
      status = 1;
      goto done;
    }
  }
  const mp_model *m = s->m;
  for (int i = 0; i < sec->ic.n; i++) {
    const m_ic *ic = &sec->ic.v[i];
    int k = -1;
    if (ic->kind == IC_VAR) {
      k = s->var_unk[ic->index];
      if (k >= 0) x0[k] = ic->value;
    } else if (ic->kind == IC_IND_I) {
      k = s->var_unk[m->elems.v[ic->index].i];
      if (k >= 0) x0[k] = ic->value;
    } else {
      const m_elem *e = &m->elems.v[ic->index];
      int a = e->n[0] ? s->var_unk[m->nodes.v[e->n[0]].v] : -1, bb = e->n[1] ? s->var_unk[m->nodes.v[e->n[1]].v] : -1;
      if (a >= 0) {
        x0[a] = ic->value + (bb >= 0 ? x0[bb] : 0);
        k = a;
      } else if (bb >= 0) {
        x0[bb] = -ic->value;
        k = bb;
      }
    }
    if (k >= 0) given[k] = 1;
  }

  /* delay() needs the run's history */
  {
    unsigned char *seen = xcalloc((size_t)xpool_count(s->pool) + 1, 1);
    int any = 0;
    for (int i = 0; i < n && !any; i++) any = has_delay(s->res[i], seen);
    for (int i = 0; i < sec->print.n && !any; i++) any = has_delay(sec->print.v[i].x, seen);
    free(seen);
    if (any) {
      H.s = s;
      H.n = n;
      H.xs = xcalloc((size_t)n + 1, sizeof(double));
      H.xds = xcalloc((size_t)n + 1, sizeof(double));
      for (int k = 0; k < 4; k++) H.vals[k] = xcalloc((size_t)s->nvars + 1, sizeof(double));
      s->delay = hist_delay;
      s->delay_user = &H;
      hist_add(&H, t0, x0, NULL);
    }
  }
  /* breakpoints and switching functions */
  S.seen = xcalloc((size_t)xpool_count(s->pool) + 1, 1);
  for (int i = 0; i < n; i++) scan_node(&S, s->res[i]);
  free(S.seen);
  S.seen = NULL;
  if (bps.n > 1) qsort(bps.v, (size_t)bps.n, sizeof(double), dbl_cmp);
  {
    int k = 0;
    for (int i = 0; i < bps.n; i++)
      if (k == 0 || bps.v[i] - bps.v[k - 1] > 1e-12 * T) bps.v[k++] = bps.v[i];
    bps.n = k;
  }
  if (S.modes.n) {
    m_item *mi = xcalloc((size_t)S.modes.n, sizeof(m_item));
    for (int i = 0; i < S.modes.n; i++) mi[i].x = S.modes.v[i];
    modes = items_compile(s, mi, S.modes.n);
    free(mi);
    EV.prog = modes;
    EV.n = modes->n;
    EV.at_start = xcalloc((size_t)EV.n + 1, sizeof(double));
    EV.probe = xcalloc((size_t)EV.n + 1, sizeof(double));
    EV.at_end = xcalloc((size_t)EV.n + 1, sizeof(double));
    EV.end_t = NAN;
    EV.xs = xcalloc(nx, sizeof(double));
    EV.xds = xcalloc(nx, sizeof(double));
    EV.window_t = xcalloc((size_t)EV.n + 1, sizeof(double));
    for (int k = 0; k < EV.n; k++) EV.window_t[k] = -INFINITY;
    EV.window_n = xcalloc((size_t)EV.n + 1, sizeof(int));
    EV.held = xcalloc((size_t)EV.n + 1, 1);
    EV.warned = xcalloc((size_t)EV.n + 1, 1);
    EV.nomask = xcalloc((size_t)EV.n + 1, 1);
    EV.masked = EV.nomask;
    EV.tol = 1e-12 * T;
    EV.last_held = -1;
  }

  form_prime_defs(s, t0, x0);
  /* consistent start (the right limit when a breakpoint sits at t0) */
  double h_init = 1e-9 * T;
  int ib = 0;
  while (ib < bps.n && bps.v[ib] <= t0 + 1e-12 * T) ib++;
  double t0eval = ib > 0 ? t0 + c.delta : t0;
  bdf_problem bp = {n, &c, cb_residual, cb_setup, cb_solve, s->differential};
  bdf_opts bo = {rtol, atol, sec->opt_set[OPT_HMAX] ? sec->opt[OPT_HMAX] : T / 10,
                 sec->opt_set[OPT_HMIN] ? sec->opt[OPT_HMIN] : 1e-14 * T, sec->opt_set[OPT_H0] ? sec->opt[OPT_H0] : 0,
                 sec->opt_set[OPT_MAXORD] ? (int)sec->opt[OPT_MAXORD] : 5};
  if (consistent(&c, t0, h_init, x0, xc, y, jumped, rtol, atol, st, &msg)) {
    /* no consistent start on either branch: perhaps bodies at rest under forces their friction
     * holds, on sliding surfaces from t0 */
    int na = -1, added[SLIDE_MAX];
    if (modes) {
      int ks[SLIDE_MAX];
      int nk = slider_zero_modes(s, &EV, &S, t0, x0, xdi, atol, -1, ks);
      const char *why = NULL;
      double sig = NAN;
      if (nk > 0)
        na = slider_enter(&SL, run, sec, s, &EV, &S, ks, nk, &c, &bo, t0, h_init, x0, xc, y, rtol, atol, st, &why,
                          &sig, added);
    }
    if (na <= 0) {
      status = 1;
      goto done;
    }
    free(msg);
    msg = NULL;
    for (int j = 0; j < na; j++) slide_record_open(tab, &SL.fns.v[added[j]], t0);
    if (slider_settle(&SL, n, run, sec, tab, &c, &EV, s, t0, h_init, x0, xc, y, rtol, atol, st, &msg)) {
      status = 1;
      goto done;
    }
    if (slider_any_free(&SL)) slider_rate(&SL, &c, n, t0, h_init, xc, y, rtol, atol, st);
    memset(jumped, 0, (size_t)n);
    st->events++;
    vec_push(tab->event_times, t0);
  }
  for (int i = 0; i < n; i++)
    if (given[i] && jumped[i] && !run->quiet) {
      mp_loc none = {NULL, 0, 0};
      char wb[160];
      diag_warning(run->d, none, "%s: the initial value of %s (%g) contradicts a constraint; it starts at %g",
                   where(run, sec, wb, sizeof wb), s->unk_name[i], x0[i], xc[i]);
    }
  b = b_main = bdf_new(&bp, &bo);
  if (SL.cur >= 0) b = SL.sets.v[SL.cur].b; /* started on sliding surfaces */
  bdf_init(b, t0, xc, y, 0);
  if (H.s) {
    H.b = b;
    H.t.n = H.x.n = H.xd.n = 0; /* the consistent start replaces the guess */
    hist_add(&H, t0, xc, y);
  }
  int grid = sec->print_n, gi = 1;
  if (fip && four && sec->fourier_n) {
    F.ip = fip;
    F.nh = sec->fourier_n;
    F.N = 32 * F.nh > 1024 ? 32 * F.nh : 1024;
    F.T = sec->fourier_T;
    F.ts = tf - F.T;
    F.f = xcalloc((size_t)fip->n * (size_t)F.N + 1, sizeof(double));
    while (F.next < F.N && four_time(&F, F.next) <= t0 + 1e-12 * T) four_take(s, &F, t0eval, xc, y);
  }
  add_row_right(tab, s, ip, t0, t0, c.delta, xc, y, xi, row);
  if (modes) {
    for (int i = 0; i < c.n; i++) EV.xs[i] = xc[i] + h_init * y[i];
    ev_modes(s, &EV, t0 + h_init, EV.xs, y, EV.at_start);
  }
  double t = t0;
  long nsteps = 0;
  /* the crawl guard: CRAWL_STEPS steps that together advance less than 1e-5 T mean the run is
   * stuck at a point it cannot pass (a discontinuity with no consistent side that it cannot
   * follow as a sliding mode): stop there with a message rather than crawl on to maxsteps */
  enum { CRAWL_STEPS = 10000 };
  double crawl_t = t0;
  long crawl_n = 0;
  /* hbefore: the last step the integrator chose freely (not cut short to land on a breakpoint or a
   * predicted switching point: those landing steps shrink to nothing just before the event, and
   * a restart scaled from them would climb back from 1e-9 T over twenty steps at every event) */
  double hlast = 0, hbefore = 0;
  progress *pg = progress_new(!run->quiet); /* shown only on a terminal, after half a second */
  const int trace = getenv("MPSIM_TRACE") != NULL; /* a developer's view of the stepping */
  while (t < tf) {
    double tstop = ib < bps.n && bps.v[ib] < tf ? bps.v[ib] : tf;
    int at_bp = ib < bps.n && bps.v[ib] <= tstop;
    c.left_t = at_bp ? tstop : NAN;
    double plo = NAN, phi_ = NAN;
    int forced = 0;
    if (modes && hlast > 0 && ev_predict(s, &EV, b, t, hlast, tstop, &plo, &phi_)) {
      if (phi_ - t <= 4 * EV.tol) {
        forced = 1; /* the switching point is here: no step to take */
      } else {
        tstop = plo;
        at_bp = 0;
        c.left_t = NAN;
      }
    }
    double tprev = t;
    int rc = forced ? 0 : bdf_step(b, tstop, &t);
    hlast = t - tprev;
    if (hlast > 0 && (t < tstop || hbefore == 0)) hbefore = hlast;
    if (trace) fprintf(stderr, "trace: step %.12g -> %.12g (tstop %.12g) rc %d order %d%s\n", tprev, t, tstop, rc,
                       bdf_get_stats(b)->order, forced ? " event predicted" : "");
    if (rc == BDF_ERR_FAIL && SL.cur >= 0 && slider_relax(&SL, n)) {
      /* the sigmas of an index-2 sliding phase fail the error test: go on without them */
      double ta = bdf_t(b);
      memcpy(xc, bdf_x(b), sizeof(double) * (size_t)c.n);
      memcpy(y, bdf_xd(b), sizeof(double) * (size_t)c.n);
      bdf_init(b, ta, xc, y, fmax(1e-3 * hbefore, 1e-9 * T));
      t = ta;
      hlast = 0;
      continue;
    }
    if (rc < 0 && modes) {
      /* a start exactly on a sliding surface (a block at rest under a force below its friction):
       * no step gets past it on either branch; slide on a switching function that is zero here */
      double ta = bdf_t(b);
      memcpy(x0, bdf_x(b), sizeof(double) * (size_t)c.n);
      memcpy(xdi, bdf_xd(b), sizeof(double) * (size_t)c.n);
      /* every switching function at zero here at once: blocks at rest together stick together */
      int ks[SLIDE_MAX], added[SLIDE_MAX];
      int nk = slider_zero_modes(s, &EV, &S, ta, x0, xdi, atol, -1, ks), na = -1;
      if (nk > 0) {
        const char *why = NULL;
        double sig = NAN;
        na = slider_enter(&SL, run, sec, s, &EV, &S, ks, nk, &c, &bo, ta, h_init, x0, xc, y, rtol, atol, st, &why, &sig,
                          added);
      }
      form_set(s, ta, x0, xdi);
      if (na > 0) {
        for (int j = 0; j < na; j++) slide_record_open(tab, &SL.fns.v[added[j]], ta);
        char *m2 = NULL;
        if (slider_settle(&SL, n, run, sec, tab, &c, &EV, s, ta, h_init, x0, xc, y, rtol, atol, st, &m2)) {
          free(msg);
          msg = m2;
          status = 1;
          break;
        }
        b = SL.cur >= 0 ? SL.sets.v[SL.cur].b : b_main;
        if (H.s) H.b = b;
        if (slider_any_free(&SL)) slider_rate(&SL, &c, n, ta, h_init, xc, y, rtol, atol, st);
        double hre = fmax(1e-3 * hbefore, 1e-9 * T);
        if (hre > 1e-2 * T) hre = 1e-2 * T;
        bdf_init(b, ta, xc, y, hre);
        st->events++;
        vec_push(tab->event_times, ta);
        for (int i = 0; i < c.n; i++) EV.xs[i] = xc[i] + h_init * y[i];
        ev_modes(s, &EV, ta + h_init, EV.xs, y, EV.at_start);
        t = ta;
        hlast = 0;
        continue;
      }
    }
    if (rc < 0) {
      strbuf sb = {0};
      sb_printf(&sb, "the transient stopped at time %.10g: %s", bdf_t(b), bdf_reason(rc));
      msg = sb_take(&sb);
      status = 1;
      break;
    }
    progress_update(pg, t, t0, tf, nsteps, st->events);
    if (!forced && ++nsteps > maxsteps) {
      strbuf sb = {0};
      sb_printf(&sb, "the transient stopped at time %.10g: more than maxsteps = %ld steps", t, maxsteps);
      msg = sb_take(&sb);
      status = 1;
      break;
    }
    if (++crawl_n >= CRAWL_STEPS) {
      if (t - crawl_t < 1e-5 * T) {
        strbuf sb = {0};
        sb_printf(&sb, "the transient stopped at time %.10g: %d steps advanced it by only %.3g s (%.3g s "
                  "per step)", t, (int)CRAWL_STEPS, t - crawl_t, (t - crawl_t) / CRAWL_STEPS);
        int k = modes ? EV.last_held : -1;
        if (k >= 0) {
          strbuf ex = {0};
          x_print(s->pool, S.mode_src.v[k], &ex, model_xname, (void *)m);
          sb_printf(&sb, ": the switching function '%s' keeps changing here and has no consistent side, a sliding "
                    "mode mpsim cannot follow (it follows those of sgn, stp, abs, comparisons and if of them)",
                    sb_str(&ex));
          sb_free(&ex);
        } else {
          sb_puts(&sb, ": the model has a point it cannot pass (a discontinuity, or a solution that ceases to exist)");
        }
        msg = sb_take(&sb);
        status = 1;
        break;
      }
      crawl_t = t;
      crawl_n = 0;
    }
    /* a state event inside the step cuts it short; it comes before a breakpoint at the step's end */
    double tl = NAN, te = NAN;
    int se = forced || (modes && ev_locate(s, &EV, b, tprev, t, &tl, &te));
    if (forced) {
      tl = t;
      te = phi_;
    }
    int bp_here = !se && at_bp && t == tstop;
    int event = se || bp_here;
    double tend = se ? te : t;
    if (grid) {
      for (; gi <= grid; gi++) {
        double tg = gi == grid ? tf : t0 + T * gi / grid;
        if (tg > tend + (event ? 1e-12 * T : 0)) break;
        if (event && fabs(tg - tend) <= 1e-12 * T) break; /* the event's rows below */
        items_eval_interp(s, ip, b, tg, xi, xdi);
        row[0] = tg;
        memcpy(row + 1, ip->out, sizeof(double) * (size_t)ip->n);
        table_add_row(tab, row);
      }
    } else if (!event) {
      add_row(tab, s, ip, t, t, bdf_x(b), bdf_xd(b), row);
    }
    while (F.f && F.next < F.N) {
      double tj = four_time(&F, F.next);
      if (tj > tend + (event ? 1e-12 * T : 0) || (event && fabs(tj - tend) <= 1e-12 * T)) break;
      bdf_interp(b, tj, xi, xdi);
      four_take(s, &F, tj, xi, xdi);
    }
    if (!event) {
      if (modes) ev_accept(s, &EV, b, tprev, t);
      if (H.s) hist_add(&H, t, bdf_x(b), bdf_xd(b));
      if (SL.cur >= 0 && hlast > 0) {
        /* a member just off its surface, with its branch held: it leaves the set once its g is
         * on the branch's side; g moving back (a graze) puts the solution on the surface again */
        const slide_set *se_ = &SL.sets.v[SL.cur];
        double gv[SLIDE_MAX], gm[SLIDE_MAX];
        slide_g(se_->sys, t, bdf_x(b), bdf_xd(b), gv);
        bdf_interp(b, t - 0.5 * hlast, xi, xdi);
        slide_g(se_->sys, t - 0.5 * hlast, xi, xdi, gm);
        double hre = fmax(1e-3 * hbefore, 1e-9 * T);
        if (hre > 1e-2 * T) hre = 1e-2 * T;
        int stop_run = 0;
        for (int i = 0; i < se_->k; i++) {
          if (SL.free_[i]) continue;
          if (gv[i] * SL.side[i] > 0) {
            memcpy(x0, bdf_x(b), sizeof(double) * (size_t)c.n);
            memcpy(xdi, bdf_xd(b), sizeof(double) * (size_t)c.n);
            b = slider_leave(&SL, i, s, &EV, &c, &bo, b_main, x0, xdi);
            slider_apply(&SL, &c, &EV, s, run->ls);
            char *m2 = NULL;
            if (consistent(&c, t, h_init, x0, xc, y, NULL, rtol, atol, st, &m2)) {
              memcpy(xc, x0, sizeof(double) * (size_t)c.n);
              memcpy(y, xdi, sizeof(double) * (size_t)c.n);
            }
            free(m2);
            bdf_init(b, t, xc, y, hre);
            for (int j = 0; j < c.n; j++) EV.xs[j] = xc[j] + h_init * y[j];
            ev_modes(s, &EV, t + h_init, EV.xs, y, EV.at_start);
            if (H.s) H.b = b;
            hlast = 0;
            break;
          }
          if ((gv[i] - gm[i]) * SL.side[i] < 0) {
            double side = SL.side[i];
            memcpy(x0, bdf_x(b), sizeof(double) * (size_t)c.n);
            SL.free_[i] = 1;
            slider_apply(&SL, &c, &EV, s, run->ls);
            char *m2 = NULL;
            if (!consistent(&c, t, h_init, x0, xc, y, NULL, rtol, atol, st, &m2) && fabs(xc[n + i]) <= 1 + 1e-6) {
              free(m2);
              m2 = NULL;
              slide_record_open(tab, &SL.fns.v[se_->fn[i]], t);
              if (slider_settle(&SL, n, run, sec, tab, &c, &EV, s, t, h_init, x0, xc, y, rtol, atol, st, &m2)) {
                free(msg);
                msg = m2;
                status = 1;
                stop_run = 1;
                break;
              }
              slider_rate(&SL, &c, n, t, h_init, xc, y, rtol, atol, st);
              st->events++;
              vec_push(tab->event_times, t);
              bdf_init(b, t, xc, y, hre);
              for (int j = 0; j < c.n; j++) EV.xs[j] = xc[j] + h_init * y[j];
              ev_modes(s, &EV, t + h_init, EV.xs, y, EV.at_start);
              hlast = 0;
              break;
            }
            free(m2);
            SL.free_[i] = 0;
            SL.side[i] = side;
            slider_apply(&SL, &c, &EV, s, run->ls);
          }
        }
        if (stop_run) break;
      }
      continue;
    }
    double tgrid = grid && gi <= grid ? (gi == grid ? tf : t0 + T * gi / grid) : NAN;
    int rows_here = !grid || fabs(tgrid - tend) <= 1e-12 * T;
    double trow = grid ? tgrid : tend;
    /* the left limit */
    if (se) {
      bdf_interp(b, tl, xi, xdi);
      if (rows_here) add_row(tab, s, ip, trow, tl, xi, xdi, row);
      bdf_interp(b, te, x0, NULL);
    } else {
      if (rows_here) add_row(tab, s, ip, trow, t - c.delta, bdf_x(b), bdf_xd(b), row);
      memcpy(x0, bdf_x(b), sizeof(double) * (size_t)c.n);
    }
    st->events++;
    vec_push(tab->event_times, tend);
    int kch = -1;
    if (se && modes) {
      ev_modes_at(s, &EV, b, te, EV.probe);
      kch = ev_differs(&EV, EV.at_start, EV.probe);
    }
    if (SL.cur >= 0 && kch == EV.n) {
      /* a sigma reached an end of [-1, 1]: the solution leaves that surface on that side */
      int slot = (int)EV.probe[EV.n], i = (slot > 0 ? slot : -slot) - 1;
      if (i >= 0 && i < SL.sets.v[SL.cur].k && SL.free_[i]) {
        double side = slot > 0 ? 1 : -1;
        slider_end(&SL, i, side, run, sec, tab, tend);
        slider_apply(&SL, &c, &EV, s, run->ls);
        x0[n + i] = side;
      }
    }
    int crc = consistent(&c, tend, h_init, x0, xc, y, NULL, rtol, atol, st, &msg);
    /* another event asks more than either branch gives: off that surface at once */
    if (!crc) crc = slider_settle(&SL, n, run, sec, tab, &c, &EV, s, tend, h_init, x0, xc, y, rtol, atol, st, &msg);
    const char *why = NULL;
    double sig = NAN;
    if (crc && modes && kch < EV.n) {
      /* no consistent branch on either side: the dynamics push the solution back onto the
       * switching surface from both sides, a sliding mode; follow it (Filippov), beside any
       * followed already. At a breakpoint (kch < 0: a force step on a body at rest that its
       * friction holds) the candidates are the switching functions at zero there. */
      int added[SLIDE_MAX], ks[SLIDE_MAX];
      int na = -2;
      if (kch >= 0)
        na = slider_enter(&SL, run, sec, s, &EV, &S, &kch, 1, &c, &bo, tend, h_init, x0, xc, y, rtol, atol, st, &why,
                          &sig, added);
      if (na == -2) {
        /* other switching functions at zero here too (neighbours coming to rest together): all at once */
        bdf_interp(b, tend, xi, xdi);
        int nk = slider_zero_modes(s, &EV, &S, tend, x0, xdi, atol, kch, ks);
        if (nk > (kch >= 0 ? 1 : 0))
          na = slider_enter(&SL, run, sec, s, &EV, &S, ks, nk, &c, &bo, tend, h_init, x0, xc, y, rtol, atol, st, &why,
                            &sig, added);
      }
      if (na > 0) {
        for (int j = 0; j < na; j++) slide_record_open(tab, &SL.fns.v[added[j]], tend);
        free(msg);
        msg = NULL;
        /* the new surfaces may ask more of the ones followed already than they can give */
        crc = slider_settle(&SL, n, run, sec, tab, &c, &EV, s, tend, h_init, x0, xc, y, rtol, atol, st, &msg);
        b = SL.sets.v[SL.cur].b;
        if (H.s) H.b = b;
      }
    }
    if (crc) {
      if (kch >= 0 && kch < EV.n) {
        strbuf ex = {0}, sb = {0};
        x_print(s->pool, S.mode_src.v[kch], &ex, model_xname, (void *)m);
        sb_printf(&sb, "at time %.10g the switching function '%s' has no consistent branch on either side: the "
                  "solution is pushed back onto the switching point from both sides (a sliding mode), which mpsim "
                  "cannot follow here: %s", tend, sb_str(&ex), why ? why : "?");
        if (isfinite(sig)) sb_printf(&sb, " (%g)", sig);
        sb_printf(&sb, " (%s)", msg);
        free(msg);
        msg = sb_take(&sb);
        sb_free(&ex);
      }
      status = 1;
      break;
    }
    if (slider_any_free(&SL)) slider_rate(&SL, &c, n, tend, h_init, xc, y, rtol, atol, st);
    /* restart with a step like the last ones, cut well down: the dynamics on the new branch may be
     * much faster (a stiff contact), and the error test shrinks a too long step in a few tries,
     * while growing a too short one takes dozens of steps */
    double hre = fmax(1e-3 * hbefore, 1e-9 * T);
    if (hre > 1e-2 * T) hre = 1e-2 * T;
    bdf_init(b, tend, xc, y, hbefore > 0 ? hre : 0);
    if (H.s) {
      hist_add(&H, tend, x0, NULL);
      hist_add(&H, tend, xc, y);
    }
    if (rows_here) {
      add_row_right(tab, s, ip, trow, tend, c.delta, xc, y, xi, row);
      if (grid) gi++;
    }
    /* a Fourier sample at an event takes the right limit */
    while (F.f && F.next < F.N && fabs(four_time(&F, F.next) - tend) <= 1e-12 * T)
      four_take(s, &F, bp_here ? tend + c.delta : tend, xc, y);
    if (modes) {
      int held = ev_restart(s, &EV, c.n, kch, tend, xc, y, h_init, T);
      if (held >= 0 && !run->quiet) {
        strbuf ex = {0};
        x_print(s->pool, S.mode_src.v[held], &ex, model_xname, (void *)m);
        mp_loc none = {NULL, 0, 0};
        char wb[160];
        diag_warning(run->d, none, "%s: the switching function '%s' changed more than 10 times within "
                     "%g s near time %.10g (chattering); its branch is held until it settles",
                     where(run, sec, wb, sizeof wb), sb_str(&ex), 1e-9 * T, tend);
        sb_free(&ex);
      }
    }
    if (bp_here) ib++;
    t = tend;
    hlast = 0;
  }
  progress_done(pg);
  progress_free(pg);
done:
  if (H.s) {
    s->delay = NULL;
    s->delay_user = NULL;
    vec_free(H.t);
    vec_free(H.x);
    vec_free(H.xd);
    free(H.xs);
    free(H.xds);
    for (int k = 0; k < 4; k++) free(H.vals[k]);
  }
  if (F.f) {
    if (!status && F.next >= F.N) four_finish(&F, four);
    free(F.f);
  }
  st->factorizations = ls_factor_count(run->ls) + ls_refactor_count(run->ls) + SL.lus;
  st->steps += SL.steps;
  st->rejected += SL.rejected;
  st->newton_iters += SL.newton;
  st->residuals += SL.residuals;
  for (int i = -1; i < SL.sets.n; i++) {
    const bdf *bb = i < 0 ? b_main : SL.sets.v[i].b;
    if (!bb) continue;
    const bdf_stats *bs = bdf_get_stats(bb);
    st->steps += bs->steps;
    st->rejected += bs->rejected;
    st->newton_iters += bs->newton_iters;
    st->residuals += bs->residuals;
    if (i >= 0) st->factorizations += ls_factor_count(SL.sets.v[i].sys->ls) + ls_refactor_count(SL.sets.v[i].sys->ls);
  }
  st->wall_seconds += now_s() - wall0;
  if (status) {
    tab->failed = 1;
    tab->message = msg;
  } else {
    free(msg);
  }
  bdf_free(b_main);
  for (int i = 0; i < SL.sets.n; i++) slide_set_free(&SL, &SL.sets.v[i]);
  vec_free(SL.sets);
  for (int i = 0; i < SL.fns.n; i++) {
    free(SL.fns.v[i].mask);
    free(SL.fns.v[i].text);
  }
  vec_free(SL.fns);
  items_free(modes);
  free(EV.at_start);
  free(EV.probe);
  free(EV.at_end);
  free(EV.xs);
  free(EV.xds);
  free(EV.window_t);
  free(EV.window_n);
  free(EV.held);
  free(EV.warned);
  free(EV.nomask);
  vec_free(bps);
  vec_free(S.modes);
  vec_free(S.mode_src);
  free(c.r);
  free(x0);
  free(xc);
  free(y);
  free(xi);
  free(xdi);
  free(row);
  free(given);
  free(jumped);
  return status;
}
