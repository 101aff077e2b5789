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
 * Switching functions that depend on the solution (state events) are the next release's work;
 * here they are watched, and a run whose switching function changes sign stops with a message
 * saying so instead of giving a silently wrong answer.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "analysis.h"
#include "bdf.h"

/* ---- items -------------------------------------------------------------------------------------- */

item_prog *items_compile(mp_system *s, const m_item *items, int n) {
  item_prog *ip = xcalloc(1, sizeof *ip);
  ip->n = n;
  xnode **outs = xmalloc(sizeof(xnode *) * (size_t)(n + 1));
  for (int i = 0; i < n; i++) outs[i] = items[i].x;
  ip->prog = xprog_compile(s->pool, n, outs);
  ip->out = xcalloc((size_t)n + 1, sizeof(double));
  free(outs);
  return ip;
}

void items_free(item_prog *ip) {
  if (!ip) return;
  xprog_free(ip->prog);
  free(ip->out);
  free(ip);
}

void items_eval(mp_system *s, item_prog *ip, double t, const double *x, const double *xd) {
  form_set(s, t, x, xd);
  s->vals[s->src_var] = 1;
  form_eval_outdefs(s, t);
  xeval ev = {s->vals, t, NULL, NULL};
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
        add_mode(S, x_ufn(p, e->u.ufn, e->u.order + 1, g), e);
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
      for (int k = 0; k < 1000000; k++) {
        double base = td + k * per;
        int any = 0;
        for (int j = 0; j < 4; j++) {
          xnode *g = a[0];
          double before = S->bps->n;
          roots(S, g, base + corner[j]);
          any |= S->bps->n > before;
        }
        if (!(per > 0) || base > eval_t(s, a[0], S->tf) + 1) break;
        (void)any;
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
  long setups_failed;
} tctx;

static double eval_time(const tctx *c, double t) { return t == c->left_t ? t - c->delta : t; }

static int cb_residual(void *user, double t, const double *x, const double *xd, double *r) {
  tctx *c = user;
  return form_eval(c->s, eval_time(c, t), x, xd, 0, r, 0, NULL);
}

static int cb_setup(void *user, double t, const double *x, const double *xd, double cj) {
  tctx *c = user;
  form_eval(c->s, eval_time(c, t), x, xd, cj, c->r, 1, NULL);
  int bad;
  return ls_factor(c->run->ls, c->s->jac, &bad);
}

static int cb_solve(void *user, double *b) {
  tctx *c = user;
  ls_solve(c->run->ls, b);
  for (int i = 0; i < c->n; i++)
    if (!isfinite(b[i])) return 1;
  return 0;
}

/* Consistent values at the right limit of t from x0: one implicit Euler step of length h solved
 * for the derivatives y. States keep x0 unless the step moves them (a forced jump). Returns 0,
 * or 1 with *msg. jumped[k] is set for states that jumped. */
static int consistent_at(tctx *c, double t, double h, const double *x0, double *xc, double *y,
                         unsigned char *jumped, double rtol, double atol, mp_stats *st, char **msg, int depth) {
  mp_system *s = c->s;
  int n = c->n;
  double *x = xmalloc(sizeof(double) * (size_t)(n + 1)), *r = xmalloc(sizeof(double) * (size_t)(n + 1));
  memset(y, 0, sizeof(double) * (size_t)n);
  int ok = 0, bad = -1;
  for (int it = 0; it < 30; it++) {
    for (int i = 0; i < n; i++) x[i] = x0[i] + h * y[i];
    if (form_eval(s, t + h, x, y, 1 / h, r, 1, &bad)) break;
    st->newton_iters++;
    st->factorizations++;
    int bc = -1;
    if (ls_factor(c->run->ls, s->jac, &bc)) {
      strbuf b = {0};
      sb_printf(&b, "the equations are singular at time %g (unknown %s): the initial values cannot be made "
                "consistent", t, bc >= 0 && bc < n ? s->unk_name[bc] : "?");
      *msg = sb_take(&b);
      free(x);
      free(r);
      return 1;
    }
    ls_solve(c->run->ls, r);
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
  if (!ok) {
    strbuf b = {0};
    if (bad >= 0) {
      strbuf e = {0};
      form_eq_name(s, bad, &e);
      sb_printf(&b, "a value is not finite at time %g in %s: the initial values cannot be made consistent", t, sb_str(&e));
      sb_free(&e);
    } else {
      sb_printf(&b, "Newton's method did not converge while making the values consistent at time %g", t);
    }
    *msg = sb_take(&b);
    free(x);
    free(r);
    return 1;
  }
  int any_jump = 0;
  for (int i = 0; i < n; i++) {
    /* smooth motion moves a state by h*x', tiny for h = 1e-9 of the run; a jump moves it by a
     * finite amount whatever h is (and on the second pass nothing jumps any more) */
    double moved = h * y[i];
    int jump = !s->differential[i] ||
               (depth == 0 && fabs(moved) > 1e-6 * (fabs(x0[i]) + fabs(x0[i] + moved)) + 1e3 * atol);
    xc[i] = jump ? x0[i] + moved : x0[i];
    if (s->differential[i] && jump) any_jump = 1;
    if (jumped) jumped[i] = s->differential[i] && jump;
    /* what moved an algebraic unknown or a jumping state is a jump over h, not a derivative */
    if (jump) y[i] = 0;
  }
  free(x);
  free(r);
  if (any_jump && depth == 0) {
    /* the states jumped: their derivatives come from a second step after the jump */
    double *xs = xmalloc(sizeof(double) * (size_t)(n + 1));
    memcpy(xs, xc, sizeof(double) * (size_t)n);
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

static const char *bdf_reason(int st) {
  switch (st) {
    case BDF_TOO_SMALL: return "the step size fell below hmin";
    case BDF_CONV_FAIL: return "Newton's method failed repeatedly";
    case BDF_SETUP_FAIL: return "the Jacobian matrix is singular";
    case BDF_RES_FAIL: return "the equations could not be evaluated (a value is not finite)";
    case BDF_ERR_FAIL: return "the local error test failed repeatedly at the smallest step";
    default: return "the integration failed";
  }
}

static double now_s(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int tran_run(mp_run *run, const m_section *sec, item_prog *ip, mp_table *tab) {
  double wall0 = now_s();
  mp_system *s = run->s;
  int n = s->n;
  double t0 = sec->t0, tf = sec->tf, T = tf - t0;
  double rtol = sec->opt_set[OPT_RTOL] ? sec->opt[OPT_RTOL] : run->rtol > 0 ? run->rtol : 1e-6;
  double atol = sec->opt_set[OPT_ATOL] ? sec->opt[OPT_ATOL] : run->atol > 0 ? run->atol : 1e-9;
  long maxsteps = sec->opt_set[OPT_MAXSTEPS] ? (long)sec->opt[OPT_MAXSTEPS] : 10000000L;
  mp_stats *st = &tab->stats;
  tctx c = {run, s, n, fmax(1e-13 * T, 8e-16 * fmax(fabs(t0), fabs(tf))), NAN, NULL, 0};
  c.r = xcalloc((size_t)n + 1, sizeof(double));
  double *x0 = xcalloc((size_t)n + 1, sizeof(double)), *xc = xcalloc((size_t)n + 1, sizeof(double));
  double *y = xcalloc((size_t)n + 1, sizeof(double)), *xi = xcalloc((size_t)n + 1, sizeof(double));
  double *xdi = xcalloc((size_t)n + 1, sizeof(double)), *row = xcalloc((size_t)ip->n + 2, sizeof(double));
  unsigned char *given = xcalloc((size_t)n + 1, 1), *jumped = xcalloc((size_t)n + 1, 1);
  char *msg = NULL;
  int status = 0;
  bdf *b = NULL;
  item_prog *modes = NULL;
  double *mode_prev = NULL;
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

  /* breakpoints and switching functions */
  S.seen = xcalloc((size_t)xpool_count(s->pool) + 1, 1);
  for (int i = 0; i < n; i++) scan_node(&S, s->res[i]);
  free(S.seen);
  S.seen = NULL;
  qsort(bps.v, (size_t)bps.n, sizeof(double), dbl_cmp);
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
    mode_prev = xcalloc((size_t)S.modes.n, sizeof(double));
  }

  form_prime_defs(s, t0, x0);
  /* consistent start (the right limit when a breakpoint sits at t0) */
  double h_init = 1e-9 * T;
  int ib = 0;
  while (ib < bps.n && bps.v[ib] <= t0 + 1e-12 * T) ib++;
  double t0eval = ib > 0 ? t0 + c.delta : t0;
  if (consistent(&c, t0, h_init, x0, xc, y, jumped, rtol, atol, st, &msg)) {
    status = 1;
    goto done;
  }
  for (int i = 0; i < n; i++)
    if (given[i] && jumped[i] && !run->quiet) {
      mp_loc none = {NULL, 0, 0};
      diag_warning(run->d, none, "section %d: the initial value of %s (%g) contradicts a constraint; it starts at %g",
                   sec->index, s->unk_name[i], x0[i], xc[i]);
    }
  bdf_problem bp = {n, &c, cb_residual, cb_setup, cb_solve, s->differential};
  bdf_opts bo = {rtol, atol, sec->opt_set[OPT_HMAX] ? sec->opt[OPT_HMAX] : T / 10,
                 sec->opt_set[OPT_HMIN] ? sec->opt[OPT_HMIN] : 1e-14 * T, sec->opt_set[OPT_H0] ? sec->opt[OPT_H0] : 0,
                 sec->opt_set[OPT_MAXORD] ? (int)sec->opt[OPT_MAXORD] : 5};
  b = bdf_new(&bp, &bo);
  bdf_init(b, t0, xc, y, 0);
  int grid = sec->print_n, gi = 1;
  add_row(tab, s, ip, t0, t0eval, xc, y, row);
  if (modes) {
    items_eval(s, modes, t0eval, xc, y);
    memcpy(mode_prev, modes->out, sizeof(double) * (size_t)modes->n);
  }
  double t = t0;
  long nsteps = 0;
  while (t < tf) {
    double tstop = ib < bps.n && bps.v[ib] < tf ? bps.v[ib] : tf;
    int at_bp = ib < bps.n && bps.v[ib] <= tstop;
    c.left_t = at_bp ? tstop : NAN;
    double tprev = t;
    int rc = bdf_step(b, tstop, &t);
    if (rc < 0) {
      strbuf sb = {0};
      sb_printf(&sb, "the transient stopped at time %.10g: %s", bdf_t(b), bdf_reason(rc));
      if (modes) {
        /* most likely a switching function of the solution flipped inside the step */
        strbuf ex = {0};
        x_print(s->pool, S.mode_src.v[0], &ex, model_xname, (void *)m);
        sb_printf(&sb, "; the model has switching functions of the solution ('%s'%s), which need state-event "
                  "handling that this version does not have yet", sb_str(&ex), modes->n > 1 ? ", ..." : "");
        sb_free(&ex);
      }
      msg = sb_take(&sb);
      status = 1;
      break;
    }
    if (++nsteps > maxsteps) {
      strbuf sb = {0};
      sb_printf(&sb, "the transient stopped at time %.10g: more than maxsteps = %ld steps", t, maxsteps);
      msg = sb_take(&sb);
      status = 1;
      break;
    }
    int event_here = at_bp && t == tstop;
    /* rows inside the step */
    if (grid) {
      for (; gi <= grid; gi++) {
        double tg = gi == grid ? tf : t0 + T * gi / grid;
        if (tg > t + (event_here ? 1e-12 * T : 0)) break;
        if (event_here && fabs(tg - t) <= 1e-12 * T) break; /* the event's rows below */
        bdf_interp(b, tg, xi, xdi);
        add_row(tab, s, ip, tg, tg, xi, xdi, row);
      }
    } else if (!event_here) {
      add_row(tab, s, ip, t, t, bdf_x(b), bdf_xd(b), row);
    }
    (void)tprev;
    /* switching functions of the solution */
    if (modes) {
      items_eval(s, modes, event_here ? t - c.delta : t, bdf_x(b), bdf_xd(b));
      for (int k = 0; k < modes->n; k++)
        if (modes->out[k] != mode_prev[k]) {
          strbuf sb = {0}, ex = {0};
          x_print(s->pool, S.mode_src.v[k], &ex, model_xname, (void *)m);
          sb_printf(&sb, "the switching function '%s' changed between time %.10g and %.10g: this model needs "
                    "state-event handling, which this version does not have yet (no numbers past this point "
                    "are given, since they would be wrong)", sb_str(&ex), tprev, t);
          sb_free(&ex);
          msg = sb_take(&sb);
          status = 1;
          break;
        }
      if (status) break;
    }
    if (event_here) {
      int rows_here = !grid || (gi <= grid && fabs((gi == grid ? tf : t0 + T * gi / grid) - t) <= 1e-12 * T);
      double tg = grid && rows_here ? (gi == grid ? tf : t0 + T * gi / grid) : t;
      if (rows_here) add_row(tab, s, ip, tg, t - c.delta, bdf_x(b), bdf_xd(b), row);
      memcpy(x0, bdf_x(b), sizeof(double) * (size_t)n);
      st->events++;
      if (consistent(&c, t, h_init, x0, xc, y, NULL, rtol, atol, st, &msg)) {
        status = 1;
        break;
      }
      bdf_init(b, t, xc, y, 0);
      if (rows_here) {
        add_row(tab, s, ip, tg, t + c.delta, xc, y, row);
        if (grid) gi++;
      }
      if (modes) {
        items_eval(s, modes, t + c.delta, xc, y);
        memcpy(mode_prev, modes->out, sizeof(double) * (size_t)modes->n);
      }
      ib++;
    }
  }
done:
  if (b) {
    const bdf_stats *bs = bdf_get_stats(b);
    st->steps += bs->steps;
    st->rejected += bs->rejected;
    st->newton_iters += bs->newton_iters;
    st->residuals += bs->residuals;
  }
  st->factorizations = ls_factor_count(run->ls) + ls_refactor_count(run->ls);
  st->wall_seconds += now_s() - wall0;
  if (status) {
    tab->failed = 1;
    tab->message = msg;
  } else {
    free(msg);
  }
  bdf_free(b);
  items_free(modes);
  free(mode_prev);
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
