/* form_lin.c — the residual of a linear system as a sparse matrix-vector product.
 *
 * When every residual is affine in the unknowns and their derivatives with constant coefficients,
 *   F(t, x, x') = G x + C x' + f(t),
 * G and C are the constant halves of the Jacobian (on its CSC pattern) and f(t) = F(t, 0, 0) is
 * the part of the sources. Evaluating F then costs two multiply-adds per nonzero plus a program
 * for the few nonzero entries of f, instead of the general program, which recomputes every
 * product of a coefficient and an unknown; the Jacobian for any cj is G + cj*C, with no program
 * at all. Any other system keeps the general path (form_eval).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "form.h"

struct form_lin {
  double *G, *C;   /* s->nnz values each, on the Jacobian's CSC pattern */
  /* the nonzeros of G and of C by rows (CSR), for the product */
  int *grow, *gcol, *crow, *ccol;
  double *gval, *cval;
  int nf;          /* entries of f that are not identically 0 */
  int *frow;       /* their rows */
  xprog *fprog;    /* their values */
  double *fout;
};

/* How an expression depends on the unknowns. */
enum { A_CONST, A_SOURCE, A_AFFINE, A_OTHER };

typedef struct classifier {
  const mp_system *s;
  unsigned char *memo; /* class + 1 by node id, 0: not yet known */
} classifier;

static int is_unknown_var(const mp_system *s, int var) {
  return var >= 0 && var < s->nvars && (s->var_unk[var] >= 0 || s->dvar_unk[var] >= 0);
}

static int classify(classifier *c, const xnode *e) {
  if (c->memo[e->id]) return c->memo[e->id] - 1;
  int k = A_CONST;
  switch (e->kind) {
    case X_NUM:
      k = A_CONST;
      break;
    case X_TIME:
      k = A_SOURCE;
      break;
    case X_VAR:
      k = is_unknown_var(c->s, e->var) ? A_AFFINE : A_SOURCE; /* e.g. the source-stepping scale */
      break;
    case X_NEG:
      k = classify(c, e->args[0]);
      break;
    case X_ADD:
    case X_SUB: {
      int a = classify(c, e->args[0]), b = classify(c, e->args[1]);
      k = a > b ? a : b;
      break;
    }
    case X_MUL: {
      int a = classify(c, e->args[0]), b = classify(c, e->args[1]);
      if (a == A_OTHER || b == A_OTHER || (a == A_AFFINE && b != A_CONST) || (b == A_AFFINE && a != A_CONST))
        k = A_OTHER;
      else
        k = a > b ? a : b;
      break;
    }
    case X_DIV: {
      int a = classify(c, e->args[0]), b = classify(c, e->args[1]);
      if (a == A_OTHER || b >= A_AFFINE || (a == A_AFFINE && b != A_CONST))
        k = A_OTHER;
      else
        k = a > b ? a : b;
      break;
    }
    default: /* powers, comparisons, functions: fine of time alone, else not affine */
      if (e->kind == X_FN && e->fn == FN_DELAY) {
        k = A_OTHER; /* reads the history of the run */
        break;
      }
      for (int i = 0; i < e->nargs; i++) {
        int a = classify(c, e->args[i]);
        if (a >= A_AFFINE) {
          k = A_OTHER;
          break;
        }
        if (a > k) k = a;
      }
      if (k != A_OTHER && e->kind == X_FN && (e->fn == FN_RND || e->fn == FN_GAUSS)) k = A_SOURCE;
      break;
  }
  c->memo[e->id] = (unsigned char)(k + 1);
  return k;
}

static xnode *zero_unknowns(void *user, int var) {
  mp_system *s = user;
  return is_unknown_var(s, var) ? x_num(s->pool, 0) : NULL;
}

/* The nonzeros of values v on the CSC pattern of s, by rows. */
static void to_rows(const mp_system *s, const double *v, int **rowp, int **colp, double **valp) {
  int n = s->n, nz = 0;
  int *rp = xcalloc((size_t)n + 2, sizeof(int));
  for (int p = 0; p < s->nnz; p++)
    if (v[p] != 0) {
      rp[s->rowind[p] + 2]++;
      nz++;
    }
  for (int i = 0; i < n; i++) rp[i + 2] += rp[i + 1];
  int *col = xmalloc(sizeof(int) * (size_t)(nz + 1));
  double *val = xmalloc(sizeof(double) * (size_t)(nz + 1));
  for (int j = 0; j < n; j++)
    for (int p = s->colptr[j]; p < s->colptr[j + 1]; p++)
      if (v[p] != 0) {
        int q = rp[s->rowind[p] + 1]++;
        col[q] = j;
        val[q] = v[p];
      }
  *rowp = rp;
  *colp = col;
  *valp = val;
}

int form_lin_prepare(mp_system *s) {
  if (s->lin) return 1;
  if (!s->linear || s->n == 0) return 0;
  classifier c = {s, xcalloc((size_t)xpool_count(s->pool) + 1, 1)};
  int ok = 1;
  for (int i = 0; i < s->n && ok; i++) ok = classify(&c, s->res[i]) != A_OTHER;
  free(c.memo);
  if (!ok) return 0;

  form_lin *L = xcalloc(1, sizeof *L);
  size_t nz = s->nnz > 0 ? (size_t)s->nnz : 1;
  L->G = xmalloc(sizeof(double) * nz);
  L->C = xmalloc(sizeof(double) * nz);
  double *zero = xcalloc((size_t)s->n, sizeof(double));
  double src = s->vals[s->src_var];
  form_jac_split(s, 0, zero, zero, L->G, L->C); /* constant: any point will do */
  s->vals[s->src_var] = src;
  free(zero);
  to_rows(s, L->G, &L->grow, &L->gcol, &L->gval);
  to_rows(s, L->C, &L->crow, &L->ccol, &L->cval);

  xnode **f = xmalloc(sizeof(xnode *) * (size_t)s->n);
  L->frow = xmalloc(sizeof(int) * (size_t)s->n);
  for (int i = 0; i < s->n; i++) {
    xnode *fi = x_subst(s->pool, s->res[i], zero_unknowns, s);
    if (x_is_num(fi, 0)) continue;
    L->frow[L->nf] = i;
    f[L->nf++] = fi;
  }
  L->fprog = xprog_compile(s->pool, L->nf, f);
  L->fout = xmalloc(sizeof(double) * (size_t)(L->nf + 1));
  free(f);
  s->lin = L;
  return 1;
}

int form_lin_residual(mp_system *s, double t, const double *x, const double *xd, double *r) {
  const form_lin *L = s->lin;
  int n = s->n;
  const int *gr = L->grow, *gc = L->gcol, *cr = L->crow, *cc = L->ccol;
  const double *gv = L->gval, *cv = L->cval;
  double sum = 0;
  for (int i = 0; i < n; i++) {
    double a = 0, b = 0;
    for (int p = gr[i]; p < gr[i + 1]; p++) a += gv[p] * x[gc[p]];
    if (xd)
      for (int p = cr[i]; p < cr[i + 1]; p++) b += cv[p] * xd[cc[p]];
    r[i] = a + b;
    sum += r[i];
  }
  if (L->nf) {
    xeval ev = {s->vals, t, NULL, NULL};
    xprog_eval(L->fprog, &ev, L->fout);
    for (int k = 0; k < L->nf; k++) {
      r[L->frow[k]] += L->fout[k];
      sum += L->fout[k];
    }
  }
  return !isfinite(sum);
}

void form_lin_jac(mp_system *s, double cj) {
  const form_lin *L = s->lin;
  for (int p = 0; p < s->nnz; p++) s->jac[p] = L->G[p] + cj * L->C[p];
}

void form_lin_free(form_lin *L) {
  if (!L) return;
  free(L->G);
  free(L->C);
  free(L->grow);
  free(L->gcol);
  free(L->gval);
  free(L->crow);
  free(L->ccol);
  free(L->cval);
  free(L->frow);
  xprog_free(L->fprog);
  free(L->fout);
  free(L);
}
