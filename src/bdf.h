/* bdf.h — the transient integrator: variable-step, variable-order (1-5) BDF in
 * fixed-leading-coefficient form for implicit systems F(t, x, x') = 0 (analyses.md section 2).
 *
 * The integrator knows nothing about models or sparse matrices: it sees the system through the
 * callbacks of bdf_problem, in the way of SUNDIALS' IDA. It keeps the history of the solution as
 * modified divided differences, so it can interpolate anywhere inside the last step (output points
 * and, later, event location) and restart at order 1 after a discontinuity.
 *
 * Analyse once, compute many: bdf_new() allocates every array; bdf_step() allocates nothing.
 */
#ifndef MPSIM_BDF_H
#define MPSIM_BDF_H

typedef struct bdf_problem {
  int n;          /* number of unknowns */
  void *user;
  /* r = F(t, x, xd). Returns 0, or nonzero when F cannot be evaluated there (the step is then
   * retried with a smaller step). */
  int (*residual)(void *user, double t, const double *x, const double *xd, double *r);
  /* Evaluates J = dF/dx + cj * dF/dxd at (t, x, xd) and factors it. Returns 0, or nonzero
   * when J is singular (the step is retried smaller; repeated failure ends the run). */
  int (*setup)(void *user, double t, const double *x, const double *xd, double cj);
  /* Solves J * dx = b in place with the factors of the last setup. Returns 0 on success. */
  int (*solve)(void *user, double *b);
  /* 1 for unknowns that take part in the local error test (differential unknowns), 0 for the
   * others (algebraic unknowns). NULL: all take part. Not copied: keep it alive. */
  const unsigned char *err_mask;
} bdf_problem;

typedef struct bdf_opts {
  double rtol;    /* relative tolerance (default 1e-6) */
  double atol;    /* absolute tolerance (default 1e-9); error weight 1/(rtol*|x_i| + atol) */
  double hmax;    /* largest step (0: no limit) */
  double hmin;    /* smallest step before failing (0: 1e-14 * |t|-scale) */
  double h0;      /* first step (0: automatic) */
  int maxord;     /* 1..5 (0: 5) */
} bdf_opts;

typedef struct bdf_stats {
  long steps;         /* accepted steps */
  long rejected;      /* steps rejected by the error test or by Newton failures */
  long err_fails;     /* rejected by the error test */
  long conv_fails;    /* rejected because Newton did not converge */
  long newton_iters;
  long setups;        /* Jacobian evaluations + factorisations */
  long residuals;     /* residual evaluations */
  int order;          /* order used in the last step */
  double h;           /* size of the last step */
} bdf_stats;

typedef struct bdf bdf;

/* Status codes of bdf_step. */
enum {
  BDF_OK = 0,
  BDF_TOO_SMALL = -1,    /* the step fell below hmin */
  BDF_CONV_FAIL = -2,    /* Newton failed repeatedly */
  BDF_SETUP_FAIL = -3,   /* the matrix stayed singular */
  BDF_RES_FAIL = -4,     /* the residual could not be evaluated */
  BDF_ERR_FAIL = -5      /* the error test failed repeatedly (10 times in a row, or at hmin) */
};

bdf *bdf_new(const bdf_problem *p, const bdf_opts *o);
void bdf_free(bdf *b);

/* Starts (or restarts, after a discontinuity) at t with consistent x and xd, at order 1.
 * h: the first step to try (0: choose from the tolerances and xd). */
void bdf_init(bdf *b, double t, const double *x, const double *xd, double h);
/* Which unknowns take part in the local error test from now on (NULL: all); call bdf_init next. */
void bdf_set_err_mask(bdf *b, const unsigned char *mask);

/* Takes one step without passing tstop (the step is cut to land on tstop exactly when it would
 * pass it). Returns BDF_OK and sets *t to the time reached, or a negative status. */
int bdf_step(bdf *b, double tstop, double *t);

/* x and xd at time t inside the last step [t_n - h_n, t_n] from the interpolating polynomial
 * (either may be NULL). At t = t_n they are the step's solution. */
void bdf_interp(const bdf *b, double t, double *x, double *xd);

/* The same for the unknowns idx[0..m) only (output rows that read a few of many unknowns);
 * x[idx[k]] and xd[idx[k]] are written, nothing else. */
void bdf_interp_some(const bdf *b, double t, const int *idx, int m, double *x, double *xd);

/* Current solution and time. */
const double *bdf_x(const bdf *b);
const double *bdf_xd(const bdf *b);
double bdf_t(const bdf *b);
const bdf_stats *bdf_get_stats(const bdf *b);

#endif
