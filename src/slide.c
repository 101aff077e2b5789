/* slide.c — the augmented systems of sliding modes (see slide.h): the Filippov substitution of
 * the expressions that jump with the sign of a switching function, and the system with one more
 * unknown (sigma) and one more equation (g = 0, or sigma = sigma_b) built beside the original,
 * with its own Jacobian pattern, compiled programs and KLU analysis. Built once per switching
 * function when the run first slides on it; nothing here runs inside the step loop. */
#include "slide.h"

#include <stdlib.h>
#include <string.h>

/* ---- the switching function of a mode ---------------------------------------------------------- */

static int is_cmp(int k) { return k == X_LT || k == X_LE || k == X_GT || k == X_GE; }

xnode *slide_switching_fn(xpool *p, xnode *mode) {
  if (mode->kind == X_FN && mode->fn == FN_SGN) return mode->args[0];
  if (is_cmp(mode->kind)) return x_sub(p, mode->args[0], mode->args[1]);
  if ((mode->kind == X_NE || mode->kind == X_EQ) && x_is_num(mode->args[1], 0) && is_cmp(mode->args[0]->kind))
    return slide_switching_fn(p, mode->args[0]);
  return NULL;
}

/* ---- the substitution ---------------------------------------------------------------------------- */

typedef struct subctx {
  xpool *p;
  xnode *g, *neg_g, *sigma;
  xnode **memo;
  int nmemo;
} subctx;

/* Expressions whose value is 0 or 1. */
static int is_bool(const xnode *e) {
  switch (e->kind) {
    case X_LT: case X_LE: case X_GT: case X_GE: case X_EQ: case X_NE: case X_NOT: case X_AND: case X_OR: return 1;
    case X_FN: return e->fn == FN_STP;
    default: return 0;
  }
}

/* +1 when a is g, -1 when a is -g, else 0. */
static int sign_of(subctx *c, xnode *a) {
  if (a == c->g) return 1;
  if (a == c->neg_g) return -1;
  return 0;
}

/* (1 + k*sigma)/2: the convex combination of a 0/1 value that is 1 on the side k*g > 0 */
static xnode *half(subctx *c, int k) {
  xpool *p = c->p;
  xnode *s = k > 0 ? c->sigma : x_neg(p, c->sigma);
  return x_mul(p, x_num(p, 0.5), x_add(p, x_num(p, 1), s));
}

static xnode *rebuild(subctx *c, xnode *e, xnode **a) {
  if (e->kind == X_FN) return x_fn(c->p, (xfn)e->fn, e->nargs, a);
  if (e->kind == X_UFN) return x_ufn(c->p, e->u.ufn, e->u.order, a[0]);
  if (e->nargs == 1) return x_un(c->p, (xkind)e->kind, a[0]);
  return x_bin(c->p, (xkind)e->kind, a[0], a[1]);
}

static xnode *sub(subctx *c, xnode *e) {
  int memo = (int)e->id < c->nmemo;
  if (memo && c->memo[e->id]) return c->memo[e->id];
  xpool *p = c->p;
  xnode *r = e;
  if (e->nargs) {
    xnode *small[8];
    xnode **a = e->nargs <= 8 ? small : xmalloc(sizeof(xnode *) * e->nargs);
    int changed = 0;
    for (int i = 0; i < e->nargs; i++) {
      a[i] = sub(c, e->args[i]);
      changed |= a[i] != e->args[i];
    }
    int k;
    if (e->kind == X_FN && e->fn == FN_SGN && (k = sign_of(c, e->args[0])) != 0) {
      r = k > 0 ? c->sigma : x_neg(p, c->sigma);
    } else if (e->kind == X_FN && e->fn == FN_STP && (k = sign_of(c, e->args[0])) != 0) {
      r = half(c, k);
    } else if (e->kind == X_FN && e->fn == FN_ABS && (k = sign_of(c, e->args[0])) != 0) {
      r = x_mul(p, a[0], k > 0 ? c->sigma : x_neg(p, c->sigma)); /* |a| = a*sgn(a) */
    } else if (is_cmp(e->kind) && (k = sign_of(c, x_sub(p, e->args[0], e->args[1]))) != 0) {
      /* a > b, a >= b are 1 on the side a - b > 0; a < b, a <= b on the other */
      r = half(c, (e->kind == X_GT || e->kind == X_GE) ? k : -k);
    } else if ((e->kind == X_NE || e->kind == X_EQ) && x_is_num(e->args[1], 0) && is_bool(e->args[0]) &&
               a[0] != e->args[0]) {
      r = e->kind == X_NE ? a[0] : x_sub(p, x_num(p, 1), a[0]); /* c != 0 is c itself for a 0/1 value */
    } else if (e->kind == X_NOT && is_bool(e->args[0]) && a[0] != e->args[0]) {
      r = x_sub(p, x_num(p, 1), a[0]);
    } else if (e->kind == X_FN && e->fn == FN_IF && is_bool(e->args[0]) && a[0] != e->args[0]) {
      r = x_add(p, x_mul(p, a[0], a[1]), x_mul(p, x_sub(p, x_num(p, 1), a[0]), a[2]));
    } else if (changed) {
      r = rebuild(c, e, a);
    }
    if (a != small) free(a);
  }
  if (memo) c->memo[e->id] = r;
  return r;
}

xnode *slide_subst(xpool *p, xnode *e, xnode *g, xnode *sigma, xnode **memo, int nmemo) {
  subctx c = {p, g, x_neg(p, g), sigma, memo, nmemo};
  return sub(&c, e);
}

/* ---- the augmented system ---------------------------------------------------------------------- */

slide_sys *slide_build(mp_system *s, xnode *g) {
  xpool *p = s->pool;
  int n = s->n, nv = s->nvars;
  int nmemo = xpool_count(p);
  xnode **memo = xcalloc((size_t)nmemo + 1, sizeof(xnode *));
  xnode *sigma = x_var(p, nv);
  xnode **res = xmalloc(sizeof(xnode *) * (size_t)(n + 1));
  int first = -1;
  for (int i = 0; i < n; i++) {
    res[i] = slide_subst(p, s->res[i], g, sigma, memo, nmemo);
    if (res[i] != s->res[i] && first < 0) first = i;
  }
  free(memo);
  if (first < 0) {
    free(res);
    return NULL;
  }
  slide_sys *ss = xcalloc(1, sizeof *ss);
  ss->g = g;
  ss->var_w = nv + 1;
  ss->var_sb = nv + 2;
  xnode *w = x_var(p, ss->var_w), *sb = x_var(p, ss->var_sb), *one = x_num(p, 1);
  res[n] = x_add(p, x_mul(p, w, g), x_mul(p, x_sub(p, one, w), x_sub(p, sigma, sb)));

  mp_system *a = xcalloc(1, sizeof *a);
  ss->a = a;
  a->m = s->m;
  a->pool = p;
  a->n = n + 1;
  a->nvars = nv + 3;
  a->src_var = s->src_var;
  a->res = res;
  a->unk_var = xmalloc(sizeof(int) * (size_t)(n + 1));
  a->unk_dvar = xmalloc(sizeof(int) * (size_t)(n + 1));
  memcpy(a->unk_var, s->unk_var, sizeof(int) * (size_t)n);
  memcpy(a->unk_dvar, s->unk_dvar, sizeof(int) * (size_t)n);
  a->unk_var[n] = nv;
  a->unk_dvar[n] = -1;
  a->var_unk = xmalloc(sizeof(int) * (size_t)a->nvars);
  a->dvar_unk = xmalloc(sizeof(int) * (size_t)a->nvars);
  for (int v = 0; v < a->nvars; v++) a->var_unk[v] = a->dvar_unk[v] = -1;
  for (int k = 0; k <= n; k++) {
    a->var_unk[a->unk_var[k]] = k;
    if (a->unk_dvar[k] >= 0) a->dvar_unk[a->unk_dvar[k]] = k;
  }
  a->unk_name = xmalloc(sizeof(char *) * (size_t)(n + 1));
  for (int k = 0; k < n; k++) a->unk_name[k] = xstrdup(s->unk_name[k]);
  {
    strbuf sb0 = {0};
    sb_puts(&sb0, "sgn(");
    x_print(p, g, &sb0, model_xname, (void *)s->m);
    sb_puts(&sb0, ") (the sliding-mode value)");
    a->unk_name[n] = sb_take(&sb0);
  }
  /* the extra equation is named after the first one the substitution changed */
  a->eqs = xmalloc(sizeof(feq) * (size_t)(n + 1));
  a->eq_loc = xmalloc(sizeof(mp_loc) * (size_t)(n + 1));
  memcpy(a->eqs, s->eqs, sizeof(feq) * (size_t)n);
  memcpy(a->eq_loc, s->eq_loc, sizeof(mp_loc) * (size_t)n);
  a->eqs[n] = s->eqs[first];
  a->eq_loc[n] = s->eq_loc[first];

  form_compile_jacobian(a); /* the Jacobian pattern (one for both values of w), partials, programs */
  int na = n + 1, nnz = a->nnz;
  a->vals = xcalloc((size_t)a->nvars, sizeof(double));
  a->vals[a->src_var] = 1;
  a->vals[ss->var_w] = 1;
  a->out = xcalloc((size_t)(na + a->npart + 1), sizeof(double));
  a->jac = xcalloc((size_t)(nnz ? nnz : 1), sizeof(double));
  ss->gprog = xprog_compile(p, 1, &g);
  ss->ls = ls_new(na, a->colptr, a->rowind);
  return ss;
}

void slide_free(slide_sys *ss) {
  if (!ss) return;
  ls_free(ss->ls);
  xprog_free(ss->gprog);
  form_free(ss->a);
  free(ss);
}

double slide_g(slide_sys *ss, double t, const double *x, const double *xd) {
  mp_system *a = ss->a;
  form_set(a, t, x, xd);
  xeval ev = {a->vals, t, a->delay, a->delay_user};
  double v;
  xprog_eval(ss->gprog, &ev, &v);
  return v;
}
