/* dc.c — static analysis (analyses.md 2, `DC;`): all time derivatives are zero, so C elements are
 * open, L elements short, integrator inputs zero and their outputs unknowns.
 *
 * The static equations may leave unknowns undetermined (a position indicator read by nothing, a
 * free body): a structural matching over dF/dx finds them, and each is pinned to its start value
 * in place of an equation that determines nothing new; that equation must then hold by itself,
 * or the static problem contradicts itself. The Newton iteration is damped; when it fails, gmin
 * stepping (a small conductance from every node to the reference, shrinking to zero) and then
 * source stepping (every source scaled up from zero) are tried before giving up.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "analysis.h"

typedef struct dcsys {
  mp_system *s;
  int n;
  /* the static pattern: entries of dF/dx, node diagonals, and the pinning entries */
  int *colptr, *rowind, nnz;
  int *map;        /* system CSC position -> static position, -1 when dropped */
  int *diag;       /* static position of (i, i) for node rows, -1 otherwise */
  int *pin_col;    /* for each row: the unknown pinned in its place, or -1 */
  int *pin_pos;    /* static position of (row, pin_col[row]) */
  double *vals;
  linsolve *ls;
  double *r, *dx, *xt, *rt, *x0;
  int npinned;
} dcsys;

static void dcsys_free(dcsys *D) {
  free(D->colptr);
  free(D->rowind);
  free(D->map);
  free(D->diag);
  free(D->pin_col);
  free(D->pin_pos);
  free(D->vals);
  ls_free(D->ls);
  free(D->r);
  free(D->dx);
  free(D->xt);
  free(D->rt);
  free(D->x0);
}

typedef struct { int col, row, pin, k; } sent_t;
static int sent_cmp(const void *a, const void *b) {
  const sent_t *x = a, *y = b;
  if (x->col != y->col) return x->col < y->col ? -1 : 1;
  return (x->row > y->row) - (x->row < y->row);
}

/* Builds the static pattern and the pinning of undetermined unknowns. */
static void dcsys_build(dcsys *D, mp_system *s, mp_diags *d, int quiet) {
  memset(D, 0, sizeof *D);
  D->s = s;
  int n = D->n = s->n;
  unsigned char *hasx = xcalloc((size_t)s->nnz + 1, 1);
  for (int k = 0; k < s->npart; k++)
    if (!s->part_deriv[k]) hasx[s->part_pos[k]] = 1;
  /* row lists of the static pattern, for the matching */
  int *rp = xcalloc((size_t)n + 1, sizeof(int)), *ci = xmalloc(sizeof(int) * (size_t)(s->nnz + 1));
  for (int c = 0; c < n; c++)
    for (int k = s->colptr[c]; k < s->colptr[c + 1]; k++)
      if (hasx[k]) rp[s->rowind[k] + 1]++;
  for (int i = 0; i < n; i++) rp[i + 1] += rp[i];
  int *fill = xmalloc(sizeof(int) * (size_t)(n + 1));
  memcpy(fill, rp, sizeof(int) * (size_t)n);
  for (int c = 0; c < n; c++)
    for (int k = s->colptr[c]; k < s->colptr[c + 1]; k++)
      if (hasx[k]) ci[fill[s->rowind[k]]++] = c;
  int *col_of = xmalloc(sizeof(int) * (size_t)(n + 1)), *row_of = xmalloc(sizeof(int) * (size_t)(n + 1));
  for (int i = 0; i < n; i++) col_of[i] = row_of[i] = -1;
  D->pin_col = xmalloc(sizeof(int) * (size_t)(n + 1));
  for (int i = 0; i < n; i++) D->pin_col[i] = -1;
  /* a BI whose output no static equation reads is left out: its output holds its start value */
  const mp_model *m = s->m;
  for (int i = 0; i < n; i++) {
    if (s->eqs[i].kind != FEQ_BLOCK || m->elems.v[s->eqs[i].index].type != EL_BI) continue;
    int out = s->var_unk[m->signals.v[m->elems.v[s->eqs[i].index].out].var];
    int read = 0;
    for (int k = s->colptr[out]; k < s->colptr[out + 1]; k++) read |= hasx[k];
    if (read) continue;
    D->pin_col[i] = out;
    col_of[i] = -2; /* taken out of the matching */
    row_of[out] = -2;
  }
  form_matching(n, n, rp, ci, col_of, row_of, 1);
  /* pair the rows and columns left over */
  int c = 0, nund = 0;
  strbuf und = {0};
  for (int i = 0; i < n; i++) {
    if (col_of[i] != -1) continue;
    while (c < n && row_of[c] != -1) c++;
    if (c >= n) break;
    D->pin_col[i] = c;
    row_of[c] = -3;
    if (nund++ < 8) sb_printf(&und, "%s%s", und.len ? ", " : "", s->unk_name[c]);
    c++;
  }
  if (nund && !quiet) {
    mp_loc none = {NULL, 0, 0};
    diag_note(d, none, "the static equations leave %d unknown%s undetermined (%s%s); %s their initial value%s",
              nund, nund == 1 ? "" : "s", sb_str(&und), nund > 8 ? ", ..." : "", nund == 1 ? "it keeps" : "they keep",
              nund == 1 ? "" : "s");
  }
  sb_free(&und);
  /* the static CSC: kept entries, node diagonals, pinning entries, sorted by column then row */
  int nnodes = m->nodes.n - 1, nz = 0;
  sent_t *ents = xmalloc(sizeof(sent_t) * (size_t)(s->nnz + n + 1));
  for (int col = 0; col < n; col++)
    for (int k = s->colptr[col]; k < s->colptr[col + 1]; k++) {
      int row = s->rowind[k];
      if (D->pin_col[row] >= 0 || !(hasx[k] || (row == col && row < nnodes))) continue;
      ents[nz++] = (sent_t){col, row, 0, k};
    }
  for (int row = 0; row < n; row++)
    if (D->pin_col[row] >= 0) ents[nz++] = (sent_t){D->pin_col[row], row, 1, row};
  qsort(ents, (size_t)nz, sizeof(sent_t), sent_cmp);
  D->colptr = xcalloc((size_t)n + 1, sizeof(int));
  D->rowind = xmalloc(sizeof(int) * (size_t)(nz + 1));
  D->map = xmalloc(sizeof(int) * (size_t)(s->nnz + 1));
  D->diag = xmalloc(sizeof(int) * (size_t)(n + 1));
  D->pin_pos = xmalloc(sizeof(int) * (size_t)(n + 1));
  for (int i = 0; i < n; i++) D->diag[i] = D->pin_pos[i] = -1;
  for (int k = 0; k < s->nnz; k++) D->map[k] = -1;
  for (int j = 0; j < nz; j++) {
    const sent_t *e = &ents[j];
    D->rowind[j] = e->row;
    D->colptr[e->col + 1]++;
    if (e->pin) {
      D->pin_pos[e->row] = j;
    } else {
      D->map[e->k] = j;
      if (e->row == e->col && e->row < nnodes) D->diag[e->row] = j;
    }
  }
  for (int col = 0; col < n; col++) D->colptr[col + 1] += D->colptr[col];
  free(ents);
  D->nnz = nz;
  D->vals = xcalloc((size_t)nz + 1, sizeof(double));
  D->ls = ls_new(n, D->colptr, D->rowind);
  D->r = xcalloc((size_t)n + 1, sizeof(double));
  D->dx = xcalloc((size_t)n + 1, sizeof(double));
  D->xt = xcalloc((size_t)n + 1, sizeof(double));
  D->rt = xcalloc((size_t)n + 1, sizeof(double));
  D->x0 = xcalloc((size_t)n + 1, sizeof(double));
  for (int i = 0; i < n; i++) D->npinned += D->pin_col[i] >= 0;
  free(hasx);
  free(rp);
  free(ci);
  free(fill);
  free(col_of);
  free(row_of);
}

/* The static residual (pinned rows replaced by x_c - x0_c, gmin added) and, with jac, the
 * static Jacobian in D->vals. Returns 0, or 1 when a value is not finite. */
static int dc_eval(dcsys *D, double t, const double *x, double gmin, double *r, int jac, int *bad) {
  mp_system *s = D->s;
  int st = form_eval(s, t, x, NULL, 0, r, jac, bad);
  int nnodes = s->m->nodes.n - 1;
  for (int i = 0; i < D->n; i++) {
    if (D->pin_col[i] >= 0) r[i] = x[D->pin_col[i]] - D->x0[D->pin_col[i]];
    else if (i < nnodes) r[i] += gmin * x[i];
  }
  if (jac) {
    memset(D->vals, 0, sizeof(double) * (size_t)D->nnz);
    for (int k = 0; k < s->nnz; k++)
      if (D->map[k] >= 0) D->vals[D->map[k]] += s->jac[k];
    for (int i = 0; i < D->n; i++) {
      if (D->pin_pos[i] >= 0) D->vals[D->pin_pos[i]] = 1;
      if (gmin > 0 && D->diag[i] >= 0) D->vals[D->diag[i]] += gmin;
    }
  }
  return st;
}

static double norm2(const double *v, int n) {
  double s = 0;
  for (int i = 0; i < n; i++) s += v[i] * v[i];
  return sqrt(s);
}

/* Damped Newton at fixed gmin and source scale. Returns 0 when converged. */
static int newton(dcsys *D, double t, double *x, double gmin, mp_stats *st, int *bad_col) {
  int n = D->n;
  const double rtol = 1e-10, atol = 1e-13;
  int bad = -1;
  if (dc_eval(D, t, x, gmin, D->r, 1, &bad)) return 1;
  double fnorm = norm2(D->r, n);
  for (int it = 0; it < 100; it++) {
    st->newton_iters++;
    if (ls_factor(D->ls, D->vals, bad_col)) return 2;
    st->factorizations++;
    for (int i = 0; i < n; i++) D->dx[i] = -D->r[i];
    ls_solve(D->ls, D->dx);
    double lambda = 1, fnew = 0;
    int accepted = 0;
    for (int k = 0; k < 30; k++) {
      for (int i = 0; i < n; i++) D->xt[i] = x[i] + lambda * D->dx[i];
      if (!dc_eval(D, t, D->xt, gmin, D->rt, 0, &bad)) {
        fnew = norm2(D->rt, n);
        if (fnew <= (1 - 1e-4 * lambda) * fnorm || fnew <= 1e-300 || (fnew < 1e-12 * (1 + fnorm))) {
          accepted = 1;
          break;
        }
      }
      lambda *= 0.5;
    }
    if (!accepted) {
      /* no decrease along the Newton direction: take a small step anyway and hope */
      if (lambda < 1e-8) return 1;
    }
    double wnorm = 0;
    for (int i = 0; i < n; i++) {
      double w = fabs(lambda * D->dx[i]) / (rtol * fabs(D->xt[i]) + atol);
      if (w > wnorm) wnorm = w;
      x[i] = D->xt[i];
    }
    if (dc_eval(D, t, x, gmin, D->r, 1, &bad)) return 1;
    fnorm = norm2(D->r, n);
    if (wnorm <= 1 && lambda == 1) return 0;
    if (fnorm == 0) return 0;
  }
  return 1;
}

static char *fail_message(dcsys *D, double t, int kind, int bad_col) {
  mp_system *s = D->s;
  strbuf b = {0};
  if (kind == 2) {
    sb_printf(&b, "the static equations are singular at time %g (unknown %s)", t,
              bad_col >= 0 && bad_col < D->n ? s->unk_name[bad_col] : "?");
    return sb_take(&b);
  }
  /* the unknowns with the largest residuals */
  sb_printf(&b, "Newton's method did not converge at time %g (also with gmin and source stepping)", t);
  int shown = 0;
  for (int pass = 0; pass < 3; pass++) {
    int best = -1;
    for (int i = 0; i < D->n; i++)
      if ((best < 0 || fabs(D->r[i]) > fabs(D->r[best])) && !isnan(D->dx[i]) && D->dx[i] != INFINITY) best = i;
    if (best < 0 || !(fabs(D->r[best]) > 0)) break;
    strbuf e = {0};
    form_eq_name(s, best, &e);
    sb_printf(&b, "%s%s (residual %g)", shown++ ? ", " : "; largest residuals: ", sb_str(&e), D->r[best]);
    sb_free(&e);
    D->r[best] = 0;
  }
  return sb_take(&b);
}

int dc_solve(mp_run *run, double t, double *x, mp_stats *st, char **msg) {
  dcsys D;
  mp_system *s = run->s;
  dcsys_build(&D, s, run->d, run->quiet);
  int n = D.n, bad_col = -1, status;
  form_prime_defs(s, t, x);
  memcpy(D.x0, x, sizeof(double) * (size_t)n);
  double *start = xmalloc(sizeof(double) * (size_t)(n + 1));
  memcpy(start, x, sizeof(double) * (size_t)n);
  s->vals[s->src_var] = 1;
  status = newton(&D, t, x, 0, st, &bad_col);
  if (status == 1) {
    /* gmin stepping */
    memcpy(x, start, sizeof(double) * (size_t)n);
    status = 0;
    for (double g = 1e-2; g >= 1e-13 && !status; g *= 0.1) status = newton(&D, t, x, g, st, &bad_col);
    if (!status) status = newton(&D, t, x, 0, st, &bad_col);
  }
  if (status == 1) {
    /* source stepping */
    memcpy(x, start, sizeof(double) * (size_t)n);
    double lam = 0, dl = 0.1;
    s->vals[s->src_var] = 0;
    status = newton(&D, t, x, 0, st, &bad_col);
    double *good = xmalloc(sizeof(double) * (size_t)(n + 1));
    while (!status && lam < 1) {
      memcpy(good, x, sizeof(double) * (size_t)n);
      double next = lam + dl > 1 ? 1 : lam + dl;
      s->vals[s->src_var] = next;
      if (newton(&D, t, x, 0, st, &bad_col) == 0) {
        lam = next;
        dl *= 2;
      } else {
        memcpy(x, good, sizeof(double) * (size_t)n);
        dl *= 0.25;
        if (dl < 1e-6) status = 1;
      }
    }
    free(good);
    s->vals[s->src_var] = 1;
  }
  if (!status && D.npinned) {
    /* a pinned row's own equation must still hold */
    form_eval(s, t, x, NULL, 0, D.r, 0, NULL);
    for (int i = 0; i < n; i++) {
      if (D.pin_col[i] < 0) continue;
      double scale = 1;
      for (int k = 0; k < n; k++) scale = fmax(scale, fabs(x[k]));
      if (fabs(D.r[i]) > 1e-8 * scale) {
        strbuf e = {0}, b = {0};
        form_eq_name(s, i, &e);
        sb_printf(&b, "the static equations contradict each other: %s is left with residual %g", sb_str(&e), D.r[i]);
        *msg = sb_take(&b);
        sb_free(&e);
        status = 3;
        break;
      }
    }
  }
  if (status == 1 || status == 2) *msg = fail_message(&D, t, status, bad_col);
  free(start);
  dcsys_free(&D);
  return status ? 1 : 0;
}
