/* pz.c — poles, zeros and gain of the linearised system, and the partial fractions of *TRA
 * (analyses.md 3; interface in linear.h).
 *
 * The pencil G + sC has as many unknowns as the model; most of its infinite eigenvalues come
 * from algebraic unknowns. Those are eliminated exactly first: the rows without C entries are
 * matched to the columns without C entries (maximum matching over G's pattern) and the matched
 * block, sparse and nonsingular, is removed by a Schur complement computed with KLU. What
 * remains is the pencil Gr + s Cr of the size of the state (plus whatever the matching could not
 * remove). When Cr is invertible the problem becomes standard, A = -Cr^-1 Gr, and LAPACK's dgeev
 * finds the poles; the zeros of each output come from the state-space realisation by orthogonal
 * deflation of the system matrix (Emami-Naeini and Van Dooren's idea for one input and one
 * output), again a standard eigenproblem. Otherwise both are generalized problems (dggev) on the
 * reduced pencil and on the Rosenbrock pencil [[Gr + s Cr, Br], [c(s), d]].
 *
 * The zeros of the system matrix include the modes the input does not reach or the output does
 * not see; they cancel with equal poles (|p - z| <= 1e-8 max(1, |p|)) and are listed as
 * cancelled. The gain K of H = K prod(s - z)/prod(s - p) comes from one sparse complex solve at
 * a point s0 far from every pole and zero.
 */
#include <klu.h>
#include <lapacke.h>
#include <math.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "lapack.h"
#include "linear.h"

#define PI 3.14159265358979323846

/* ---- small helpers -------------------------------------------------------------------------------- */

int lin_cplx_cmp(const void *a, const void *b) {
  cplx x = *(const cplx *)a, y = *(const cplx *)b;
  double ax = fabs(cimag(x)), ay = fabs(cimag(y));
  if (ax != ay) return ax < ay ? -1 : 1;
  if (creal(x) != creal(y)) return creal(x) < creal(y) ? -1 : 1;
  if (cimag(x) != cimag(y)) return cimag(x) < cimag(y) ? -1 : 1;
  return 0;
}

static double fro(const double *a, size_t n) {
  double s = 0, scale = 0;
  for (size_t i = 0; i < n; i++) {
    double v = fabs(a[i]);
    if (v > scale) {
      s = 1 + s * (scale / v) * (scale / v);
      scale = v;
    } else if (v > 0) {
      s += (v / scale) * (v / scale);
    }
  }
  return scale * sqrt(s);
}

static int dbl_cmp(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return x < y ? -1 : x > y;
}

static double now_seconds(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Eigenvalues of the dense column-major n x n matrix A (destroyed) into ev. Returns 0 or -1. */
static int std_eig(int n, double *A, cplx *ev) {
  if (n == 0) return 0;
  double *wr = xmalloc(sizeof(double) * (size_t)n), *wi = xmalloc(sizeof(double) * (size_t)n);
  int info = LAPACKE_dgeev(LAPACK_COL_MAJOR, 'N', 'N', n, A, n, wr, wi, NULL, 1, NULL, 1);
  for (int i = 0; i < n && info == 0; i++) ev[i] = wr[i] + wi[i] * I;
  free(wr);
  free(wi);
  return info == 0 ? 0 : -1;
}

int lin_gen_eig(int n, double *A, double *B, cplx *ev, int *singular) {
  *singular = 0;
  if (n == 0) return 0;
  size_t nn = (size_t)n * (size_t)n;
  double na = fro(A, nn), nb = fro(B, nn);
  if (nb == 0) return 0; /* no s anywhere: every eigenvalue is infinite */
  if (na == 0) na = 1;
  for (size_t i = 0; i < nn; i++) {
    A[i] /= na;
    B[i] /= nb;
  }
  double *ar = xmalloc(sizeof(double) * (size_t)n), *ai = xmalloc(sizeof(double) * (size_t)n);
  double *be = xmalloc(sizeof(double) * (size_t)n);
  int info = LAPACKE_dggev(LAPACK_COL_MAJOR, 'N', 'N', n, A, n, B, n, ar, ai, be, NULL, 1, NULL, 1);
  int k = 0;
  if (info == 0) {
    for (int i = 0; i < n; i++) {
      double aa = hypot(ar[i], ai[i]), bb = fabs(be[i]);
      if (aa <= 1e-10 && bb <= 1e-10) {
        *singular = 1;
        continue;
      }
      if (bb <= 1e-12 * aa) continue; /* infinite */
      ev[k++] = (ar[i] + ai[i] * I) / be[i] * (na / nb);
    }
  }
  free(ar);
  free(ai);
  free(be);
  return info == 0 ? k : -1;
}

/* ---- exact elimination of the algebraic part ---------------------------------------------------------- */

typedef struct reduced {
  int n2;       /* size of the reduced pencil */
  int nelim;    /* unknowns eliminated */
  double *Gr;   /* dense column-major n2 x n2 */
  int *Cp, *Ci; /* Cr: sparse CSC n2 x n2 */
  double *Cx;
  double *Br;          /* n2, NULL without input */
  double **cr0, **cr1; /* per output, n2 */
  double *dr;          /* per output: direct term */
} reduced;

static void reduced_free(reduced *R, int nout) {
  free(R->Gr);
  free(R->Cp);
  free(R->Ci);
  free(R->Cx);
  free(R->Br);
  for (int j = 0; j < nout; j++) {
    if (R->cr0) free(R->cr0[j]);
    if (R->cr1) free(R->cr1[j]);
  }
  free(R->cr0);
  free(R->cr1);
  free(R->dr);
}

static int reduce(const lin_sys *L, reduced *R, char **msg) {
  memset(R, 0, sizeof *R);
  int n = L->n, nout = L->nout;
  const int *Ap = L->s->colptr, *Ai = L->s->rowind;
  const double *G = L->G, *C = L->C;
  unsigned char *rowC = xcalloc((size_t)n + 1, 1), *keep = xcalloc((size_t)n + 1, 1);
  for (int j = 0; j < n; j++)
    for (int p = Ap[j]; p < Ap[j + 1]; p++)
      if (C[p] != 0) rowC[Ai[p]] = keep[j] = 1;
  for (int o = 0; o < nout; o++)
    for (int j = 0; j < n; j++)
      if (L->c1[o][j] != 0) keep[j] = 1;
  /* rows without C against columns without C, over the nonzeros of G */
  int *arow = xmalloc(sizeof(int) * (size_t)(n + 1)), *acol = xmalloc(sizeof(int) * (size_t)(n + 1));
  int *rloc = xmalloc(sizeof(int) * (size_t)(n + 1)), *cloc = xmalloc(sizeof(int) * (size_t)(n + 1));
  int nra = 0, nca = 0;
  for (int i = 0; i < n; i++) rloc[i] = rowC[i] ? -1 : (arow[nra] = i, nra++);
  for (int j = 0; j < n; j++) cloc[j] = keep[j] ? -1 : (acol[nca] = j, nca++);
  int *rp = xcalloc((size_t)nra + 2, sizeof(int));
  for (int j = 0; j < n; j++)
    if (cloc[j] >= 0)
      for (int p = Ap[j]; p < Ap[j + 1]; p++)
        if (G[p] != 0 && rloc[Ai[p]] >= 0) rp[rloc[Ai[p]] + 1]++;
  for (int i = 0; i < nra; i++) rp[i + 1] += rp[i];
  int *cols = xmalloc(sizeof(int) * (size_t)(rp[nra] + 1)), *fill = xmalloc(sizeof(int) * (size_t)(nra + 1));
  for (int i = 0; i < nra; i++) fill[i] = rp[i];
  for (int j = 0; j < n; j++)
    if (cloc[j] >= 0)
      for (int p = Ap[j]; p < Ap[j + 1]; p++)
        if (G[p] != 0 && rloc[Ai[p]] >= 0) cols[fill[rloc[Ai[p]]]++] = cloc[j];
  int *col_of = xmalloc(sizeof(int) * (size_t)(nra + 1)), *row_of = xmalloc(sizeof(int) * (size_t)(nca + 1));
  int m = nra && nca ? form_matching(nra, nca, rp, cols, col_of, row_of, 0) : 0;
  free(rp);
  free(cols);
  free(fill);
  /* the matched pairs q: row mrow[q], column mcol[q]; elim_r / elim_c give q for an unknown */
  int *mrow = xmalloc(sizeof(int) * (size_t)(m + 1)), *mcol = xmalloc(sizeof(int) * (size_t)(m + 1));
  int *erow = xmalloc(sizeof(int) * (size_t)(n + 1)), *ecol = xmalloc(sizeof(int) * (size_t)(n + 1));
  for (int i = 0; i < n; i++) erow[i] = ecol[i] = -1;
  {
    int q = 0;
    for (int r = 0; r < nra; r++)
      if (col_of[r] >= 0) {
        mrow[q] = arow[r];
        mcol[q] = acol[col_of[r]];
        erow[mrow[q]] = q;
        ecol[mcol[q]] = q;
        q++;
      }
  }
  free(col_of);
  free(row_of);
  free(arow);
  free(acol);
  free(rloc);
  free(cloc);
  free(rowC);
  free(keep);
  /* the matched block Gm (m x m), factored */
  klu_common kc;
  klu_defaults(&kc);
  kc.halt_if_singular = 1;
  klu_symbolic *sym = NULL;
  klu_numeric *num = NULL;
  int *Mp = NULL, *Mi = NULL;
  double *Mx = NULL;
  if (m > 0) {
    Mp = xcalloc((size_t)m + 2, sizeof(int));
    for (int q = 0; q < m; q++) {
      int j = mcol[q];
      for (int p = Ap[j]; p < Ap[j + 1]; p++)
        if (erow[Ai[p]] >= 0 && G[p] != 0) Mp[q + 1]++;
    }
    for (int q = 0; q < m; q++) Mp[q + 1] += Mp[q];
    Mi = xmalloc(sizeof(int) * (size_t)(Mp[m] + 1));
    Mx = xmalloc(sizeof(double) * (size_t)(Mp[m] + 1));
    for (int q = 0; q < m; q++) {
      int j = mcol[q], k = Mp[q];
      for (int p = Ap[j]; p < Ap[j + 1]; p++)
        if (erow[Ai[p]] >= 0 && G[p] != 0) {
          Mi[k] = erow[Ai[p]];
          Mx[k++] = G[p];
        }
    }
    sym = klu_analyze(m, Mp, Mi, &kc);
    if (sym) num = klu_factor(Mp, Mi, Mx, sym, &kc);
    if (num && (kc.status != KLU_OK || !klu_rcond(sym, num, &kc) || !(kc.rcond > 1e-13)))
      klu_free_numeric(&num, &kc);
    if (!num) {
      /* numerically singular: keep everything in the dense pencil */
      if (sym) klu_free_symbolic(&sym, &kc);
      for (int q = 0; q < m; q++) erow[mrow[q]] = ecol[mcol[q]] = -1;
      m = 0;
    }
  }
  int n2 = n - m;
  R->n2 = n2;
  R->nelim = m;
  int *rpos = xmalloc(sizeof(int) * (size_t)(n + 1)), *cpos = xmalloc(sizeof(int) * (size_t)(n + 1));
  int *kcol = xmalloc(sizeof(int) * (size_t)(n2 + 1));
  {
    int a = 0, b = 0;
    for (int i = 0; i < n; i++) rpos[i] = erow[i] >= 0 ? -1 : a++;
    for (int j = 0; j < n; j++) {
      cpos[j] = ecol[j] >= 0 ? -1 : b;
      if (ecol[j] < 0) kcol[b++] = j;
    }
  }
  size_t nn2 = (size_t)n2 * (size_t)n2;
  if (n2 > 0 && nn2 > (size_t)1 << 28) {
    strbuf b = {0};
    sb_printf(&b,
              "the pencil has %d unknowns after eliminating the algebraic ones: too many for the dense "
              "eigenvalue problem (the limit is 16384)",
              n2);
    *msg = sb_take(&b);
    if (num) klu_free_numeric(&num, &kc);
    if (sym) klu_free_symbolic(&sym, &kc);
    free(Mp);
    free(Mi);
    free(Mx);
    free(mrow);
    free(mcol);
    free(erow);
    free(ecol);
    free(rpos);
    free(cpos);
    free(kcol);
    return 2;
  }
  R->Gr = xcalloc(nn2 + 1, sizeof(double));
  for (int b = 0; b < n2; b++) {
    int j = kcol[b];
    for (int p = Ap[j]; p < Ap[j + 1]; p++)
      if (rpos[Ai[p]] >= 0) R->Gr[(size_t)b * n2 + rpos[Ai[p]]] += G[p];
  }
  double *y = xcalloc((size_t)m + 1, sizeof(double));
  if (m > 0) {
    /* Gr -= G[R2, A'] Gm^-1 G[A'rows, K2], column by column */
    for (int b = 0; b < n2; b++) {
      int j = kcol[b], any = 0;
      memset(y, 0, sizeof(double) * (size_t)m);
      for (int p = Ap[j]; p < Ap[j + 1]; p++)
        if (erow[Ai[p]] >= 0 && G[p] != 0) {
          y[erow[Ai[p]]] += G[p];
          any = 1;
        }
      if (!any) continue;
      klu_solve(sym, num, m, 1, y, &kc);
      double *col = R->Gr + (size_t)b * n2;
      for (int q = 0; q < m; q++) {
        if (y[q] == 0) continue;
        int ja = mcol[q];
        for (int p = Ap[ja]; p < Ap[ja + 1]; p++)
          if (rpos[Ai[p]] >= 0) col[rpos[Ai[p]]] -= G[p] * y[q];
      }
    }
  }
  if (L->B) {
    R->Br = xcalloc((size_t)n2 + 1, sizeof(double));
    for (int i = 0; i < n; i++)
      if (rpos[i] >= 0) R->Br[rpos[i]] = L->B[i];
    if (m > 0) {
      int any = 0;
      for (int q = 0; q < m; q++) any |= (y[q] = L->B[mrow[q]]) != 0;
      if (any) {
        klu_solve(sym, num, m, 1, y, &kc);
        for (int q = 0; q < m; q++) {
          if (y[q] == 0) continue;
          int ja = mcol[q];
          for (int p = Ap[ja]; p < Ap[ja + 1]; p++)
            if (rpos[Ai[p]] >= 0) R->Br[rpos[Ai[p]]] -= G[p] * y[q];
        }
      }
    }
  }
  R->cr0 = xcalloc((size_t)nout + 1, sizeof(double *));
  R->cr1 = xcalloc((size_t)nout + 1, sizeof(double *));
  R->dr = xcalloc((size_t)nout + 1, sizeof(double));
  for (int o = 0; o < nout; o++) {
    R->cr0[o] = xcalloc((size_t)n2 + 1, sizeof(double));
    R->cr1[o] = xcalloc((size_t)n2 + 1, sizeof(double));
    for (int b = 0; b < n2; b++) {
      R->cr0[o][b] = L->c0[o][kcol[b]];
      R->cr1[o][b] = L->c1[o][kcol[b]];
    }
    if (m > 0) {
      int any = 0;
      for (int q = 0; q < m; q++) any |= (y[q] = L->c0[o][mcol[q]]) != 0;
      if (!any) continue;
      klu_tsolve(sym, num, m, 1, y, &kc); /* y = Gm^-T c0[A'] */
      for (int b = 0; b < n2; b++) {
        int j = kcol[b];
        double acc = 0;
        for (int p = Ap[j]; p < Ap[j + 1]; p++)
          if (erow[Ai[p]] >= 0) acc += y[erow[Ai[p]]] * G[p];
        R->cr0[o][b] -= acc;
      }
      if (L->B)
        for (int q = 0; q < m; q++) R->dr[o] -= y[q] * L->B[mrow[q]];
    }
  }
  /* Cr: C restricted to the kept rows and columns (eliminated ones hold no C) */
  R->Cp = xcalloc((size_t)n2 + 2, sizeof(int));
  for (int b = 0; b < n2; b++) {
    int j = kcol[b];
    for (int p = Ap[j]; p < Ap[j + 1]; p++)
      if (C[p] != 0 && rpos[Ai[p]] >= 0) R->Cp[b + 1]++;
  }
  for (int b = 0; b < n2; b++) R->Cp[b + 1] += R->Cp[b];
  R->Ci = xmalloc(sizeof(int) * (size_t)(R->Cp[n2] + 1));
  R->Cx = xmalloc(sizeof(double) * (size_t)(R->Cp[n2] + 1));
  for (int b = 0; b < n2; b++) {
    int j = kcol[b], k = R->Cp[b];
    for (int p = Ap[j]; p < Ap[j + 1]; p++)
      if (C[p] != 0 && rpos[Ai[p]] >= 0) {
        R->Ci[k] = rpos[Ai[p]];
        R->Cx[k++] = C[p];
      }
  }
  free(y);
  if (num) klu_free_numeric(&num, &kc);
  if (sym) klu_free_symbolic(&sym, &kc);
  free(Mp);
  free(Mi);
  free(Mx);
  free(mrow);
  free(mcol);
  free(erow);
  free(ecol);
  free(rpos);
  free(cpos);
  free(kcol);
  return 0;
}

/* ---- zeros of a state-space system with one input and one output -------------------------------------- */

/* Zeros of H(s) = c (sI - A)^-1 b + d (A column-major n x n, not modified) into z. Returns their
 * number, -1 when LAPACK fails, or -2 when H is identically zero.
 *
 * With d != 0 they are the eigenvalues of A - b c/d. With d = 0 a Householder reflection Q turns
 * c into gamma e1; if (Q b)_1 != 0 the system matrix reduces, by one Schur complement, to the
 * eigenvalues of A22 - b2 a12/b1 (blocks of Q A Q); if (Q b)_1 = 0 the zeros are those of the
 * smaller system (A22, b2, a12) and the step repeats. */
static int zeros_ss(int n, const double *A0, const double *b0, const double *c0, double d, cplx *z) {
  size_t nn = (size_t)n * (size_t)n;
  double normA = fro(A0, nn), nb = fro(b0, (size_t)n), nc = fro(c0, (size_t)n);
  if (nb == 0 || nc == 0) return d != 0 ? 0 : -2;
  double dtol = 1e-13 * nc * nb / (normA > 0 ? normA : 1);
  double *A = xmalloc(sizeof(double) * (nn + 1)), *b = xmalloc(sizeof(double) * (size_t)(n + 1));
  double *c = xmalloc(sizeof(double) * (size_t)(n + 1)), *v = xmalloc(sizeof(double) * (size_t)(n + 1));
  double *u = xmalloc(sizeof(double) * (size_t)(n + 1));
  memcpy(A, A0, sizeof(double) * nn);
  memcpy(b, b0, sizeof(double) * (size_t)n);
  memcpy(c, c0, sizeof(double) * (size_t)n);
  /* diagonal balancing D^-1 A D, D^-1 b, c D: the zeros stay, badly scaled models behave */
  {
    int ilo, ihi;
    double *sc = xmalloc(sizeof(double) * (size_t)(n + 1));
    if (LAPACKE_dgebal(LAPACK_COL_MAJOR, 'S', n, A, n, &ilo, &ihi, sc) == 0)
      for (int i = 0; i < n; i++) {
        b[i] /= sc[i];
        c[i] *= sc[i];
      }
    else
      memcpy(A, A0, sizeof(double) * nn);
    free(sc);
  }
  int result;
  if (fabs(d) > dtol) {
    for (int j = 0; j < n; j++)
      for (int i = 0; i < n; i++) A[(size_t)j * n + i] -= b[i] * c[j] / d;
    result = std_eig(n, A, z) ? -1 : n;
    goto out;
  }
  int m = n; /* current size; A has leading dimension m after each compaction */
  for (;;) {
    if (m == 0) {
      result = -2;
      break;
    }
    double g = fro(c, (size_t)m), na = fro(A, (size_t)m * m), bn = fro(b, (size_t)m);
    if (g <= 1e-13 * (na > 0 ? na : 1) * (m == n ? 0 : 1) || g == 0 || bn == 0) {
      result = -2;
      break;
    }
    for (int i = 0; i < m; i++) c[i] /= g;
    /* Householder v with (I - 2vv'/v'v) c = alpha e1 */
    double alpha = c[0] >= 0 ? -1 : 1;
    for (int i = 0; i < m; i++) v[i] = c[i];
    v[0] -= alpha;
    double vv = 0;
    for (int i = 0; i < m; i++) vv += v[i] * v[i];
    if (vv > 0) {
      double f = 2 / vv;
      /* A <- H A: u = v'A; A -= f v u' */
      for (int j = 0; j < m; j++) {
        double s = 0;
        const double *col = A + (size_t)j * m;
        for (int i = 0; i < m; i++) s += v[i] * col[i];
        u[j] = s;
      }
      for (int j = 0; j < m; j++) {
        double *col = A + (size_t)j * m, fu = f * u[j];
        for (int i = 0; i < m; i++) col[i] -= fu * v[i];
      }
      /* A <- A H: u = A v; A -= f u v' */
      for (int i = 0; i < m; i++) u[i] = 0;
      for (int j = 0; j < m; j++) {
        const double *col = A + (size_t)j * m;
        double vj = v[j];
        if (vj != 0)
          for (int i = 0; i < m; i++) u[i] += col[i] * vj;
      }
      for (int j = 0; j < m; j++) {
        double *col = A + (size_t)j * m, fv = f * v[j];
        if (fv != 0)
          for (int i = 0; i < m; i++) col[i] -= fv * u[i];
      }
      double s = 0;
      for (int i = 0; i < m; i++) s += v[i] * b[i];
      for (int i = 0; i < m; i++) b[i] -= f * s * v[i];
    }
    if (fabs(b[0]) > 1e-11 * bn) {
      /* relative degree reached: M = A22 - b2 a12 / b1, (m-1) x (m-1) */
      int k = m - 1;
      double *M = xmalloc(sizeof(double) * ((size_t)k * k + 1));
      for (int j = 0; j < k; j++)
        for (int i = 0; i < k; i++)
          M[(size_t)j * k + i] = A[(size_t)(j + 1) * m + (i + 1)] - b[i + 1] * A[(size_t)(j + 1) * m] / b[0];
      result = std_eig(k, M, z) ? -1 : k;
      free(M);
      break;
    }
    /* deflate: (A22, b2, a12) */
    int k = m - 1;
    for (int j = 0; j < k; j++) c[j] = A[(size_t)(j + 1) * m];
    for (int i = 0; i < k; i++) b[i] = b[i + 1];
    for (int j = 0; j < k; j++)
      for (int i = 0; i < k; i++) A[(size_t)j * k + i] = A[(size_t)(j + 1) * m + (i + 1)];
    m = k;
  }
out:
  free(A);
  free(b);
  free(c);
  free(v);
  free(u);
  return result;
}

/* ---- poles, zeros, gain ---------------------------------------------------------------------------------
 */

/* Removes zero/pole pairs with |p - z| <= 1e-8 max(1, |p|): each zero takes the nearest pole left. */
static void cancel_pairs(lin_tf *tf, const cplx *poles, int np) {
  unsigned char *used = xcalloc((size_t)np + 1, 1), *zgone = xcalloc((size_t)tf->nz + 1, 1);
  tf->cz = xmalloc(sizeof(cplx) * (size_t)(tf->nz + 1));
  tf->cp = xmalloc(sizeof(cplx) * (size_t)(tf->nz + 1));
  tf->ncancel = 0;
  for (int i = 0; i < tf->nz; i++) {
    int best = -1;
    double bd = 0;
    for (int k = 0; k < np; k++) {
      if (used[k]) continue;
      double dist = cabs(poles[k] - tf->z[i]);
      if (dist <= 1e-8 * fmax(1, cabs(poles[k])) && (best < 0 || dist < bd)) {
        best = k;
        bd = dist;
      }
    }
    if (best >= 0) {
      used[best] = 1;
      zgone[i] = 1;
      tf->cz[tf->ncancel] = tf->z[i];
      tf->cp[tf->ncancel++] = poles[best];
    }
  }
  int kz = 0;
  for (int i = 0; i < tf->nz; i++)
    if (!zgone[i]) tf->z[kz++] = tf->z[i];
  tf->nz = kz;
  tf->p = xmalloc(sizeof(cplx) * (size_t)(np + 1));
  tf->np = 0;
  for (int k = 0; k < np; k++)
    if (!used[k]) tf->p[tf->np++] = poles[k];
  free(used);
  free(zgone);
}

static cplx log_ratio(const lin_tf *tf, cplx s) {
  cplx acc = 0;
  for (int i = 0; i < tf->nz; i++) acc += clog(s - tf->z[i]);
  for (int i = 0; i < tf->np; i++) acc -= clog(s - tf->p[i]);
  return acc;
}

cplx lin_tf_eval(const lin_tf *tf, cplx s) {
  if (tf->zero || tf->K == 0) return 0;
  cplx l = log_ratio(tf, s);
  double mag = log(fabs(tf->K)) + creal(l);
  cplx h = exp(mag) * cexp(cimag(l) * I);
  return tf->K < 0 ? -h : h;
}

/* The eigenproblems of one lin_pz_compute, as independent tasks: task 0 the poles, task 1 + o
 * the zeros of output o. Large ones run on parallel threads (each dense problem is O(n^3)). */
typedef struct eig_job {
  int generalized;
  int n2;
  /* state space */
  const double *A, *b;
  double **c, *d;
  /* generalized: the reduced pencil */
  const double *Gr;
  const int *Cp, *Ci;
  const double *Cx;
  cplx *poles;
  cplx **z;
  int *nz;
  int poles_rc;
  int poles_singular;
  const double *Br, *dr;
  double **cr0, **cr1;
} eig_job;

static void eig_task(void *ctx, int task) {
  eig_job *J = ctx;
  int n2 = J->n2;
  size_t nn2 = (size_t)n2 * (size_t)n2;
  if (!J->generalized) {
    if (task == 0) {
      double *Ae = xmalloc(sizeof(double) * (nn2 + 1));
      memcpy(Ae, J->A, sizeof(double) * nn2);
      J->poles_rc = std_eig(n2, Ae, J->poles);
      free(Ae);
    } else {
      int o = task - 1;
      J->nz[o] = zeros_ss(n2, J->A, J->b, J->c[o], J->d[o], J->z[o]);
    }
    return;
  }
  if (task == 0) {
    double *A = xmalloc(sizeof(double) * (nn2 + 1)), *B = xcalloc(nn2 + 1, sizeof(double));
    for (size_t i = 0; i < nn2; i++) A[i] = -J->Gr[i];
    for (int j = 0; j < n2; j++)
      for (int p = J->Cp[j]; p < J->Cp[j + 1]; p++) B[(size_t)j * n2 + J->Ci[p]] += J->Cx[p];
    J->poles_rc = lin_gen_eig(n2, A, B, J->poles, &J->poles_singular);
    free(A);
    free(B);
    return;
  }
  /* the Rosenbrock pencil [[Gr + s Cr, Br], [cr0 + s cr1, dr]] */
  int o = task - 1, N = n2 + 1;
  size_t NN = (size_t)N * (size_t)N;
  double *RA = xcalloc(NN + 1, sizeof(double)), *RB = xcalloc(NN + 1, sizeof(double));
  for (int j = 0; j < n2; j++) {
    for (int i = 0; i < n2; i++) RA[(size_t)j * N + i] = -J->Gr[(size_t)j * n2 + i];
    RA[(size_t)j * N + n2] = -J->cr0[o][j];
    RB[(size_t)j * N + n2] = J->cr1[o][j];
    for (int p = J->Cp[j]; p < J->Cp[j + 1]; p++) RB[(size_t)j * N + J->Ci[p]] += J->Cx[p];
  }
  for (int i = 0; i < n2; i++) RA[(size_t)n2 * N + i] = -J->Br[i];
  RA[(size_t)n2 * N + n2] = -J->dr[o];
  int zs = 0;
  J->nz[o] = lin_gen_eig(N, RA, RB, J->z[o], &zs);
  if (J->nz[o] >= 0 && zs) J->nz[o] = -2; /* a singular system matrix: H is identically zero */
  free(RA);
  free(RB);
}

/* OpenBLAS threads (loaded with LAPACK by lapack.c) */

typedef struct task_pool {
  pthread_mutex_t lock;
  int next, ntasks;
  void (*fn)(void *, int);
  void *ctx;
} task_pool;

static void *task_worker(void *arg) {
  task_pool *tp = arg;
  for (;;) {
    pthread_mutex_lock(&tp->lock);
    int t = tp->next < tp->ntasks ? tp->next++ : -1;
    pthread_mutex_unlock(&tp->lock);
    if (t < 0) return NULL;
    tp->fn(tp->ctx, t);
  }
}

/* Runs fn(ctx, 0..ntasks-1): on parallel threads when the problems are large (size n), else in
 * order on this thread. */
static void run_tasks(int ntasks, int n, void (*fn)(void *, int), void *ctx) {
  long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
  int nth = ntasks < ncpu ? ntasks : (int)ncpu;
  if (nth > 8) nth = 8;
  if (n < 300 || nth < 2) {
    for (int t = 0; t < ntasks; t++) fn(ctx, t);
    return;
  }
  /* one BLAS thread per task: OpenBLAS's own threads on top of ours only compete */
  int blas_threads = openblas_get_num_threads();
  openblas_set_num_threads(1);
  task_pool tp = {PTHREAD_MUTEX_INITIALIZER, 0, ntasks, fn, ctx};
  pthread_t th[8];
  int started = 0;
  for (int i = 0; i < nth; i++)
    if (pthread_create(&th[started], NULL, task_worker, &tp) == 0) started++;
  if (!started) task_worker(&tp);
  for (int i = 0; i < started; i++) pthread_join(th[i], NULL);
  pthread_mutex_destroy(&tp.lock);
  openblas_set_num_threads(blas_threads);
}

int lin_pz_compute(const lin_sys *L, lin_pz *P, char **msg) {
  double t_start = now_seconds();
  memset(P, 0, sizeof *P);
  P->n = L->n;
  int nout = L->B ? L->nout : 0;
  reduced R;
  int rc = reduce(L, &R, msg);
  if (rc) {
    reduced_free(&R, L->nout);
    return rc;
  }
  int n2 = R.n2;
  P->nred = n2;
  size_t nn2 = (size_t)n2 * (size_t)n2;
  P->poles = xmalloc(sizeof(cplx) * (size_t)(n2 + 1));
  P->ntf = nout;
  P->tf = xcalloc((size_t)nout + 1, sizeof(lin_tf));
  cplx **zall = xcalloc((size_t)nout + 1, sizeof(cplx *));
  int *nzall = xcalloc((size_t)nout + 1, sizeof(int));
  /* is the reduced C invertible? */
  klu_common kc;
  klu_defaults(&kc);
  kc.halt_if_singular = 1;
  klu_symbolic *sym = NULL;
  klu_numeric *num = NULL;
  if (n2 > 0) {
    sym = klu_analyze(n2, R.Cp, R.Ci, &kc);
    if (sym) num = klu_factor(R.Cp, R.Ci, R.Cx, sym, &kc);
    if (num && (kc.status != KLU_OK || !klu_condest(R.Cp, R.Cx, sym, num, &kc) || !(kc.condest < 1e10)))
      klu_free_numeric(&num, &kc);
  }
  if (n2 == 0) {
    P->state_space = 1;
    P->npoles = 0;
    for (int o = 0; o < nout; o++) {
      zall[o] = xmalloc(sizeof(cplx));
      nzall[o] = R.dr[o] != 0 ? 0 : -2;
    }
  } else if (num) {
    /* state space: A = -Cr^-1 Gr, b = -Cr^-1 Br, c = cr0 + cr1 A, d = dr + cr1 b */
    P->state_space = 1;
    double *A = xmalloc(sizeof(double) * (nn2 + 1));
    memcpy(A, R.Gr, sizeof(double) * nn2);
    klu_solve(sym, num, n2, n2, A, &kc);
    for (size_t i = 0; i < nn2; i++) A[i] = -A[i];
    double *b = NULL, **c = xcalloc((size_t)nout + 1, sizeof(double *)),
           *d = xcalloc((size_t)nout + 1, sizeof(double));
    if (nout) {
      b = xmalloc(sizeof(double) * (size_t)(n2 + 1));
      memcpy(b, R.Br, sizeof(double) * (size_t)n2);
      klu_solve(sym, num, n2, 1, b, &kc);
      for (int i = 0; i < n2; i++) b[i] = -b[i];
    }
    for (int o = 0; o < nout; o++) {
      c[o] = xmalloc(sizeof(double) * (size_t)(n2 + 1));
      d[o] = R.dr[o];
      for (int k = 0; k < n2; k++) {
        double acc = R.cr0[o][k];
        const double *col = A + (size_t)k * n2;
        for (int i = 0; i < n2; i++)
          if (R.cr1[o][i] != 0) acc += R.cr1[o][i] * col[i];
        c[o][k] = acc;
      }
      for (int i = 0; i < n2; i++) d[o] += R.cr1[o][i] * b[i];
      zall[o] = xmalloc(sizeof(cplx) * (size_t)(n2 + 1));
    }
    eig_job J = {.generalized = 0,
                 .n2 = n2,
                 .A = A,
                 .b = b,
                 .c = c,
                 .d = d,
                 .poles = P->poles,
                 .z = zall,
                 .nz = nzall};
    run_tasks(nout + 1, n2, eig_task, &J);
    P->npoles = n2;
    if (J.poles_rc) {
      *msg = xstrdup(lapack_error() ? lapack_error() : "LAPACK dgeev failed on the state matrix");
      rc = 2;
    }
    for (int o = 0; o < nout && !rc; o++)
      if (nzall[o] == -1) {
        *msg = xstrdup(lapack_error() ? lapack_error() : "LAPACK dgeev failed on the zeros' matrix");
        rc = 2;
      }
    for (int o = 0; o < nout; o++) free(c[o]);
    free(c);
    free(d);
    free(b);
    free(A);
  } else {
    /* a singular reduced C: generalized eigenproblems on the pencil and the system matrices */
    eig_job J = {.generalized = 1,
                 .n2 = n2,
                 .Gr = R.Gr,
                 .Cp = R.Cp,
                 .Ci = R.Ci,
                 .Cx = R.Cx,
                 .poles = P->poles,
                 .z = zall,
                 .nz = nzall,
                 .Br = R.Br,
                 .dr = R.dr,
                 .cr0 = R.cr0,
                 .cr1 = R.cr1};
    for (int o = 0; o < nout; o++) zall[o] = xmalloc(sizeof(cplx) * (size_t)(n2 + 2));
    run_tasks(nout + 1, n2, eig_task, &J);
    if (J.poles_rc < 0) {
      *msg = xstrdup(lapack_error() ? lapack_error() : "LAPACK dggev failed on the pencil");
      rc = 2;
    } else if (J.poles_singular) {
      *msg = xstrdup(
          "the pencil G + sC is singular (det(G + sC) = 0 for every s): the system is not determined");
      rc = 2;
    }
    P->npoles = J.poles_rc < 0 ? 0 : J.poles_rc;
    for (int o = 0; o < nout && !rc; o++)
      if (nzall[o] == -1) {
        *msg = xstrdup(lapack_error() ? lapack_error() : "LAPACK dggev failed on the system matrix");
        rc = 2;
      }
  }
  if (num) klu_free_numeric(&num, &kc);
  if (sym) klu_free_symbolic(&sym, &kc);
  P->ninf = P->n - P->npoles;
  qsort(P->poles, (size_t)P->npoles, sizeof(cplx), lin_cplx_cmp);
  /* cancellation and gain */
  if (!rc && nout) {
    for (int o = 0; o < nout; o++) {
      lin_tf *tf = &P->tf[o];
      if (nzall[o] == -2) {
        tf->zero = 1;
        tf->z = xmalloc(sizeof(cplx));
        tf->p = xmalloc(sizeof(cplx));
        continue;
      }
      tf->nz = tf->nzeros_all = nzall[o];
      tf->z = zall[o];
      zall[o] = NULL;
      qsort(tf->z, (size_t)tf->nz, sizeof(cplx), lin_cplx_cmp);
      cancel_pairs(tf, P->poles, P->npoles);
    }
    /* H at a few points in the right half plane, scaled to the poles and zeros */
    double *mags = xmalloc(sizeof(double) * (size_t)(P->npoles + 1));
    int nm = 0;
    for (int i = 0; i < P->npoles; i++)
      if (cabs(P->poles[i]) > 0) mags[nm++] = cabs(P->poles[i]);
    double r = 1;
    if (nm) {
      qsort(mags, (size_t)nm, sizeof(double), dbl_cmp);
      r = mags[nm / 2];
    }
    free(mags);
    enum { NC = 6 };
    static const double fr[NC] = {1, 1, 0.5, 2, 1.7, 0.6}, th[NC] = {1.1, 0.6, 1.3, 0.9, 1.4, 0.3};
    cplx sv[NC], *H = xcalloc((size_t)NC * (size_t)nout + 1, sizeof(cplx));
    for (int c = 0; c < NC; c++) sv[c] = r * fr[c] * cexp(th[c] * I);
    if (lin_eval(L, sv, NC, H, NULL, msg)) rc = 2;
    for (int o = 0; o < nout && !rc; o++) {
      lin_tf *tf = &P->tf[o];
      if (tf->zero) continue;
      int best = -1;
      double bscore = -1;
      int allzero = 1;
      for (int c = 0; c < NC; c++) {
        cplx h = H[(size_t)c * nout + o];
        if (h != 0) allzero = 0;
        double sc = INFINITY;
        for (int i = 0; i < tf->nz; i++)
          sc = fmin(sc, cabs(sv[c] - tf->z[i]) / (cabs(sv[c]) + cabs(tf->z[i])));
        for (int i = 0; i < tf->np; i++)
          sc = fmin(sc, cabs(sv[c] - tf->p[i]) / (cabs(sv[c]) + cabs(tf->p[i])));
        if (h != 0 && sc > bscore) {
          bscore = sc;
          best = c;
        }
      }
      if (allzero || best < 0) {
        tf->zero = 1;
        tf->K = 0;
        continue;
      }
      cplx lk = clog(H[(size_t)best * nout + o]) - log_ratio(tf, sv[best]);
      double mag = exp(creal(lk));
      tf->K = cos(cimag(lk)) >= 0 ? mag : -mag;
      /* the factored form against the direct solve at the other points */
      tf->fit_err = isfinite(tf->K) ? 0 : INFINITY;
      for (int c = 0; c < NC && isfinite(tf->K); c++) {
        cplx h = H[(size_t)c * nout + o];
        if (c == best || h == 0) continue;
        double e = cabs(lin_tf_eval(tf, sv[c]) - h) / cabs(h);
        tf->fit_err = isnan(e) ? INFINITY : fmax(tf->fit_err, e);
      }
    }
    free(H);
  }
  for (int o = 0; o < nout; o++) free(zall[o]);
  free(zall);
  free(nzall);
  reduced_free(&R, L->nout);
  P->seconds = now_seconds() - t_start;
  return rc;
}

void lin_pz_free(lin_pz *P) {
  if (!P) return;
  free(P->poles);
  for (int o = 0; o < P->ntf; o++) {
    free(P->tf[o].z);
    free(P->tf[o].p);
    free(P->tf[o].cz);
    free(P->tf[o].cp);
  }
  free(P->tf);
  memset(P, 0, sizeof *P);
}

/* ---- partial fractions ------------------------------------------------------------------------------ */

/* A truncated power series in h = s - p with a common scale exp(e) (no overflow over thousands of
 * factors). */
typedef struct series {
  int m;
  cplx *a;
  double e;
} series;

static void ser_norm(series *S) {
  double mx = 0;
  for (int j = 0; j < S->m; j++) mx = fmax(mx, cabs(S->a[j]));
  if (mx > 0 && (mx > 1e100 || mx < 1e-100)) {
    for (int j = 0; j < S->m; j++) S->a[j] /= mx;
    S->e += log(mx);
  }
}

/* S *= (a + h) */
static void ser_mul(series *S, cplx a) {
  for (int j = S->m - 1; j >= 1; j--) S->a[j] = a * S->a[j] + S->a[j - 1];
  S->a[0] *= a;
  ser_norm(S);
}

/* S /= (a + h) */
static void ser_div(series *S, cplx a) {
  S->a[0] /= a;
  for (int j = 1; j < S->m; j++) S->a[j] = (S->a[j] - S->a[j - 1]) / a;
  ser_norm(S);
}

static int find_root(int *par, int x) {
  while (par[x] != x) x = par[x] = par[par[x]];
  return x;
}

void lin_resp_build(const lin_tf *tf, int impulse, lin_resp *r) {
  memset(r, 0, sizeof *r);
  if (tf->zero || tf->K == 0) return;
  int nq = tf->np + (impulse ? 0 : 1);
  cplx *q = xmalloc(sizeof(cplx) * (size_t)(nq + 1));
  for (int i = 0; i < tf->np; i++) q[i] = tf->p[i];
  if (!impulse) q[nq - 1] = 0;
  /* clusters of poles within 1e-6 max(1, |p|): repeated poles */
  int *par = xmalloc(sizeof(int) * (size_t)(nq + 1));
  for (int i = 0; i < nq; i++) par[i] = i;
  for (int i = 0; i < nq; i++)
    for (int j = i + 1; j < nq; j++)
      if (cabs(q[i] - q[j]) <= 1e-6 * fmax(1, fmax(cabs(q[i]), cabs(q[j]))))
        par[find_root(par, i)] = find_root(par, j);
  int *cl = xmalloc(sizeof(int) * (size_t)(nq + 1)), ncl = 0;
  int *id = xmalloc(sizeof(int) * (size_t)(nq + 1));
  for (int i = 0; i < nq; i++) id[i] = -1;
  cplx *ctr = xcalloc((size_t)nq + 1, sizeof(cplx));
  int *mult = xcalloc((size_t)nq + 1, sizeof(int));
  for (int i = 0; i < nq; i++) {
    int root = find_root(par, i);
    if (id[root] < 0) id[root] = ncl++;
    cl[i] = id[root];
    ctr[cl[i]] += q[i];
    mult[cl[i]]++;
  }
  for (int c = 0; c < ncl; c++) {
    ctr[c] /= mult[c];
    if (fabs(cimag(ctr[c])) <= 1e-6 * fmax(1, cabs(ctr[c]))) ctr[c] = creal(ctr[c]);
  }
  r->t = xmalloc(sizeof(lin_term) * (size_t)(nq + 1));
  for (int c = 0; c < ncl; c++) {
    if (cimag(ctr[c]) < 0) continue; /* the conjugate of a cluster above the axis */
    cplx p = ctr[c];
    int m = mult[c];
    series S = {m, xcalloc((size_t)m, sizeof(cplx)), log(fabs(tf->K))};
    S.a[0] = tf->K < 0 ? -1 : 1;
    for (int i = 0; i < tf->nz; i++) ser_mul(&S, p - tf->z[i]);
    for (int c2 = 0; c2 < ncl; c2++) {
      if (c2 == c) continue;
      for (int k = 0; k < mult[c2]; k++) ser_div(&S, p - ctr[c2]);
    }
    for (int k = 1; k <= m; k++) {
      cplx res = S.a[m - k] * exp(S.e);
      if (cimag(p) == 0) res = creal(res);
      lin_term t = {p, res, k - 1, cimag(p) > 0};
      r->t[r->nterms++] = t;
    }
    free(S.a);
  }
  /* the direct part: deg num >= deg den */
  if (tf->nz == nq)
    r->delta = tf->K;
  else if (tf->nz > nq)
    r->improper = 1;
  free(q);
  free(par);
  free(cl);
  free(id);
  free(ctr);
  free(mult);
}

void lin_resp_free(lin_resp *r) {
  free(r->t);
  memset(r, 0, sizeof *r);
}

double lin_resp_eval(const lin_resp *r, double t) {
  if (t < 0) return 0;
  double y = 0;
  for (int i = 0; i < r->nterms; i++) {
    const lin_term *T = &r->t[i];
    double f = 1;
    for (int k = 1; k <= T->k; k++) f *= t / k;
    if (T->conj)
      y += 2 * f * creal(T->r * cexp(T->p * t));
    else
      y += f * creal(T->r) * exp(creal(T->p) * t);
  }
  return y;
}

void lin_resp_print(const lin_resp *r, strbuf *sb) {
  int first = 1, shown = 0;
  if (r->delta != 0) {
    sb_printf(sb, "%.10g*delta(t)", r->delta);
    first = 0;
  }
  for (int i = 0; i < r->nterms; i++) {
    const lin_term *T = &r->t[i];
    double fact = 1;
    for (int k = 2; k <= T->k; k++) fact *= k;
    double A = T->conj ? 2 * cabs(T->r) / fact : creal(T->r) / fact;
    if (A == 0) continue;
    if (shown == 40) {
      sb_printf(sb, " + ... (%d terms in all)", r->nterms);
      break;
    }
    shown++;
    if (!first)
      sb_puts(sb, A < 0 ? " - " : " + ");
    else if (A < 0)
      sb_puts(sb, "-");
    first = 0;
    sb_printf(sb, "%.10g", fabs(A));
    if (T->k == 1)
      sb_puts(sb, "*t");
    else if (T->k > 1)
      sb_printf(sb, "*t^%d", T->k);
    if (creal(T->p) != 0) sb_printf(sb, "*exp(%.10g*t)", creal(T->p));
    if (T->conj) {
      double phi = carg(T->r);
      sb_printf(sb, "*cos(%.10g*t %s %.10g)", cimag(T->p), phi < 0 ? "-" : "+", fabs(phi));
    }
  }
  if (first) sb_puts(sb, "0");
}
