/* linear.h — the linear analyses of analyses.md section 3: *AC, *PZ, *TRA, *FRE.
 *
 * Every one of them starts from the linearised system of a formulated model (lin_setup): the two
 * halves of the Jacobian, G = dF/dx and C = dF/dx', at the static operating point (any point when
 * the model is linear with constant coefficients), the input column B = dF/du of the INPUT
 * source, and one output row per OUTPUT item, c(s) = c0 + s*c1. With them
 *
 *     (G + s C) X(s) = -B U(s),      Y(s) = c(s)^T X(s),      H(s) = Y(s)/U(s).
 *
 * linear.c  linearisation, the sparse complex solves of *AC, the section drivers and writers;
 * pz.c      the dense eigenproblems of *PZ (poles, zeros, gain, cancellation), the factored
 *           form that *FRE evaluates, and the partial fractions of *TRA.
 *
 * Numbers are complex doubles (C11 <complex.h>), laid out as KLU's interleaved pairs.
 */
#ifndef MPSIM_LINEAR_H
#define MPSIM_LINEAR_H

#include <complex.h>
#include <stdio.h>

#include "form.h"
#include "results.h"
#include "run.h"

typedef double complex cplx;

/* ---- the linearised system ---------------------------------------------------------------------- */

typedef struct lin_sys {
  mp_system *s; /* not owned: the pattern (s->colptr, s->rowind) and the names */
  int n, nnz;
  double *G, *C; /* values on s's pattern */
  int input;     /* the INPUT element, -1 when none */
  double *B;     /* dense column of n values; NULL when there is no input */
  int nout;
  double **c0, **c1;  /* per output: dense rows of n values (c1: the factor of s) */
  const m_item *outs; /* the output items (not owned) */
} lin_sys;

/* Builds L for the section's outputs and the input element `input` (-1: none). Returns 0, or 2
 * after a numerical failure (the operating point) described in *msg (malloc'ed). */
int lin_setup(mp_system *s, const m_section *sec, const m_item *outs, int nout, int input, lin_sys *L,
              mp_diags *d, int quiet, char **msg);
void lin_free(lin_sys *L);

/* The input of a section: its INPUT, else the model's only independent E or J; -1 when there is
 * none (ambiguous is -2). An E or J is independent when its value, definitions expanded, reads
 * no variable (only numbers, parameters, time and user functions of them). */
int lin_default_input(const mp_model *m, const m_section *sec);
int lin_source_independent(const mp_model *m, int elem);

/* What lin_eval did. */
typedef struct lin_eval_info {
  int ndone;      /* points computed */
  long factors;   /* fresh factorisations (pivoting) */
  long refactors; /* refactorisations with the kept pivot order */
  long refined;   /* points that took a step of iterative refinement */
} lin_eval_info;

/* H at each of the ns complex frequencies s (rad/s), into H[i*nout + j] (output j). Sparse complex
 * LU (KLU): analysed once, refactored per point while the pivots stay sound; one step of iterative
 * refinement where the componentwise backward error is above rounding. Returns 0, or 2 when
 * G + sC is singular at a point (*msg says where; H holds the info->ndone points before it). info
 * may be NULL. */
int lin_eval(const lin_sys *L, const cplx *sv, int ns, cplx *H, lin_eval_info *info, char **msg);

/* The frequency grid of an *AC / *FRE section in Hz (malloc'ed into *f); returns the count. */
int lin_freq_grid(const m_section *sec, double **f);

/* ---- poles and zeros (pz.c) ------------------------------------------------------------------------ */

/* One OUTPUT/INPUT transfer function in factored form H = K * prod(s - z) / prod(s - p). */
typedef struct lin_tf {
  int nz, np;
  cplx *z, *p; /* after cancellation, sorted (|imag|, then real, then imag) */
  int ncancel;
  cplx *cz, *cp; /* the cancelled pairs: zero cz[i] with pole cp[i] */
  double K;
  int zero;       /* H is identically zero */
  int nzeros_all; /* finite zeros before cancellation */
  double fit_err; /* largest relative difference between the factored form and the direct
                     sparse solve at the check points: above 1e-6 the zeros are numerically
                     unreliable (zeros of high multiplicity, say) */
} lin_tf;

typedef struct lin_pz {
  int n;           /* unknowns of the full system */
  int nred;        /* size of the pencil after the exact elimination */
  int state_space; /* the reduced C was invertible: standard eigenproblems */
  int npoles;
  cplx *poles; /* every finite eigenvalue, sorted */
  int ninf;    /* infinite eigenvalues (n - npoles) */
  int ntf;     /* = L->nout when there is an input, else 0 */
  lin_tf *tf;
  double seconds;
} lin_pz;

/* Poles of L, and with an input the zeros, cancellations and gain of every output. Returns 0, or
 * 2 with *msg after a numerical failure. */
int lin_pz_compute(const lin_sys *L, lin_pz *P, char **msg);
void lin_pz_free(lin_pz *P);

/* K * prod(s - z) / prod(s - p), computed with logarithms (no overflow for many factors). */
cplx lin_tf_eval(const lin_tf *tf, cplx s);

/* Sorting key of analyses.md: |imag|, then real part, then imag. */
int lin_cplx_cmp(const void *a, const void *b);

/* Finite eigenvalues lambda of det(A - lambda*B) = 0 for dense column-major n x n matrices
 * (destroyed): QZ on the pencil normalised to unit norms; lambda is infinite when
 * |beta| <= 1e-12*|alpha| (analyses.md's rule with the normalised pencil's norm 1). Returns the
 * number of finite ones written to ev, or -1 when LAPACK fails; *singular is set when some pair
 * (alpha, beta) is zero (a singular pencil). */
int lin_gen_eig(int n, double *A, double *B, cplx *ev, int *singular);

/* ---- responses: partial fractions (pz.c) -------------------------------------------------------------- */

/* A term r * t^k / k! * exp(p t); with conj set the term and its conjugate (2 Re(...)). */
typedef struct lin_term {
  cplx p, r;
  int k;
  int conj;
} lin_term;

typedef struct lin_resp {
  int nterms;
  lin_term *t;
  double delta; /* coefficient of delta(t) (a direct part of the Laplace transform) */
  int improper; /* derivatives of delta(t) too: the transform is improper beyond that */
} lin_resp;

/* Inverse Laplace transform of H(s)/s (step) or H(s) (impulse). */
void lin_resp_build(const lin_tf *tf, int impulse, lin_resp *r);
void lin_resp_free(lin_resp *r);
/* The response at time t (0 before t = 0; delta terms left out). */
double lin_resp_eval(const lin_resp *r, double t);
/* The response as a formula: sum of A*t^k*exp(a*t)*cos(w*t + phi) terms. */
void lin_resp_print(const lin_resp *r, strbuf *sb);

/* ---- sections ---------------------------------------------------------------------------------------- */

/* Runs the *AC, *PZ, *TRA or *FRE section k of in->model: tables go to res->tables, *PZ prints to
 * out and writes DIR/STEM.N.pz.txt, *TRA prints its formula to out. *status follows run.c's rules
 * (1: model error, 2: numerical failure, 3: a file could not be written). */
void lin_section(const run_input *in, mp_diags *d, mp_results *res, int k, FILE *out, int *status);

#endif
