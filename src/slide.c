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

/* The residuals res0[0..n) with the sign of g replaced by sigma, in a new array with room for
 * SLIDE_MAX more; res[i] == res0[i] where nothing changes. *changed: the first that changes, -1
 * when none does. */
static xnode **subst_all(xpool *p, xnode *const *res0, int n, xnode *g, xnode *sigma, int *changed) {
  int nmemo = xpool_count(p);
  xnode **memo = xcalloc((size_t)nmemo + 1, sizeof(xnode *));
  xnode **res = xmalloc(sizeof(xnode *) * (size_t)(n + SLIDE_MAX));
  *changed = -1;
  for (int i = 0; i < n; i++) {
    res[i] = slide_subst(p, res0[i], g, sigma, memo, nmemo);
    if (res[i] != res0[i] && *changed < 0) *changed = i;
  }
  free(memo);
  return res;
}

int slide_affects(mp_system *s, xnode *g) {
  int first;
  xnode **res = subst_all(s->pool, s->res, s->n, g, x_var(s->pool, s->nvars), &first);
  free(res);
  return first >= 0;
}

slide_sys *slide_build(mp_system *s, xnode *const *g, int k) {
  xpool *p = s->pool;
  int n = s->n, nv = s->nvars;
  slide_sys *ss = xcalloc(1, sizeof *ss);
  ss->n = n;
  ss->k = k;
  /* sigma_i, w_i and sigma_b_i are variables nv + 3i, nv + 3i + 1, nv + 3i + 2 */
  xnode **res = NULL;
  int first[SLIDE_MAX];
  for (int i = 0; i < k; i++) {
    ss->g[i] = g[i];
    ss->var_w[i] = nv + 3 * i + 1;
    ss->var_sb[i] = nv + 3 * i + 2;
    int ch;
    xnode **r = subst_all(p, res ? res : s->res, n, g[i], x_var(p, nv + 3 * i), &ch);
    free(res);
    res = r;
    first[i] = ch >= 0 ? ch : 0;
  }
  xnode *one = x_num(p, 1);
  for (int i = 0; i < k; i++) {
    xnode *w = x_var(p, ss->var_w[i]), *sb = x_var(p, ss->var_sb[i]), *sigma = x_var(p, nv + 3 * i);
    res[n + i] = x_add(p, x_mul(p, w, g[i]), x_mul(p, x_sub(p, one, w), x_sub(p, sigma, sb)));
  }

  mp_system *a = xcalloc(1, sizeof *a);
  int na = n + k;
  ss->a = a;
  a->m = s->m;
  a->pool = p;
  a->n = na;
  a->nvars = nv + 3 * k;
  a->src_var = s->src_var;
  a->res = res;
  a->unk_var = xmalloc(sizeof(int) * (size_t)na);
  a->unk_dvar = xmalloc(sizeof(int) * (size_t)na);
  memcpy(a->unk_var, s->unk_var, sizeof(int) * (size_t)n);
  memcpy(a->unk_dvar, s->unk_dvar, sizeof(int) * (size_t)n);
  for (int i = 0; i < k; i++) {
    a->unk_var[n + i] = nv + 3 * i;
    a->unk_dvar[n + i] = -1;
  }
  a->var_unk = xmalloc(sizeof(int) * (size_t)a->nvars);
  a->dvar_unk = xmalloc(sizeof(int) * (size_t)a->nvars);
  for (int v = 0; v < a->nvars; v++) a->var_unk[v] = a->dvar_unk[v] = -1;
  for (int j = 0; j < na; j++) {
    a->var_unk[a->unk_var[j]] = j;
    if (a->unk_dvar[j] >= 0) a->dvar_unk[a->unk_dvar[j]] = j;
  }
  a->unk_name = xmalloc(sizeof(char *) * (size_t)na);
  for (int j = 0; j < n; j++) a->unk_name[j] = xstrdup(s->unk_name[j]);
  /* each extra equation is named after the first one its substitution changed */
  a->eqs = xmalloc(sizeof(feq) * (size_t)na);
  a->eq_loc = xmalloc(sizeof(mp_loc) * (size_t)na);
  memcpy(a->eqs, s->eqs, sizeof(feq) * (size_t)n);
  memcpy(a->eq_loc, s->eq_loc, sizeof(mp_loc) * (size_t)n);
  for (int i = 0; i < k; i++) {
    strbuf sb0 = {0};
    sb_puts(&sb0, "sgn(");
    x_print(p, g[i], &sb0, model_xname, (void *)s->m);
    sb_puts(&sb0, ") (the sliding-mode value)");
    a->unk_name[n + i] = sb_take(&sb0);
    a->eqs[n + i] = s->eqs[first[i]];
    a->eq_loc[n + i] = s->eq_loc[first[i]];
  }

  form_compile_jacobian(a); /* the Jacobian pattern (one for every choice of the w_i), partials, programs */
  a->vals = xcalloc((size_t)a->nvars, sizeof(double));
  a->vals[a->src_var] = 1;
  for (int i = 0; i < k; i++) a->vals[ss->var_w[i]] = 1;
  a->out = xcalloc((size_t)(na + a->npart + 1), sizeof(double));
  a->jac = xcalloc((size_t)(a->nnz ? a->nnz : 1), sizeof(double));
  ss->gprog = xprog_compile(p, k, ss->g);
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

void slide_g(slide_sys *ss, double t, const double *x, const double *xd, double *out) {
  mp_system *a = ss->a;
  form_set(a, t, x, xd);
  xeval ev = {a->vals, t, a->delay, a->delay_user};
  xprog_eval(ss->gprog, &ev, out);
}
