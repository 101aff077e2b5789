/* bdf.c — variable-step, variable-order BDF for F(t, x, x') = 0 (see bdf.h), in the
 * fixed-leading-coefficient form of DASSL/IDA (Brenan, Campbell & Petzold, ch. 5; Hindmarsh et
 * al., "SUNDIALS"): the history is a set of modified divided differences phi[j] over the last
 * k+1 points, the predictor is their sum, and the corrector is a Newton iteration on
 *   F(t_n+1, x_pred + e, xd_pred + cj*e) = 0,   cj = alpha_s / h,
 * with a matrix J = dF/dx + cj*dF/dxd that is reused across steps while it still converges.
 *
 * A step: set_coeffs (step and order may have changed) -> predict -> corrector -> error_test ->
 * complete_step (choose next order and step, update phi); a rejected step is undone by restore
 * and retried smaller. Integration runs forward in t only.
 */
#include "bdf.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "util.h"

#define MAXORD 5
#define MAXFAIL 10 /* error-test failures, or corrector failures, on one step */
#define NEWTON_MAXIT 4
#define EPCON 0.33      /* corrector tolerance as a fraction of the error test's bound of 1 */
#define RATEMAX 0.9     /* slower Newton convergence than this is a failure */
#define LAND_SLACK 1e-3 /* stretch a step this much rather than leave a sliver before tstop */

/* Why a step attempt failed; the corrector's failures are all retried with h/4. */
enum { FAIL_NONE, FAIL_CONV, FAIL_RES, FAIL_SETUP, FAIL_ERR };

struct bdf {
  bdf_problem p;
  double rtol, atol, hmax, hmin, h0;
  int n, maxord, nmask;

  double *phi[MAXORD + 1]; /* modified divided differences; phi[0] = x_n */
  double *x, *xd;          /* solution at tn */
  double *xn, *xdn;        /* the step being attempted (swapped with x, xd on acceptance) */
  double *xpred, *xdpred;  /* predictor */
  double *ee;              /* accumulated correction x_n+1 - x_pred */
  double *r;               /* residual, then Newton update */
  double *ewt;             /* error weights for this step */
  double *ewte;            /* the same, 0 for the unknowns outside the error test */
  double *emask;           /* 1 for the unknowns of the error test, 0 for the others */
  int wvalid;              /* ewt and ewte belong to x (complete_step keeps them up to date) */

  double alpha[MAXORD + 1], beta[MAXORD + 1], gamma[MAXORD + 1], sigma[MAXORD + 1];
  double psi[MAXORD + 1], psi_saved[MAXORD + 1];
  double tn, hh, hused;
  double cj, cjlast, cjold; /* cj of this step, of the previous one, of the matrix */
  double ck;                /* error constant of the order-k test */
  double ss, oldnrm;        /* Newton convergence rate estimate, first correction norm */
  int kk, kused, ns, phase;
  long nst; /* steps since the last bdf_init */
  int force_setup;

  /* from error_test, for complete_step and the failure handler */
  int knew;
  double err_k, err_km1, terr_k, terr_km1, nrm_kp1;

  bdf_stats st;
};

/* ---- norms ---------------------------------------------------------------------------------- */

/* Weighted RMS norm over the unknowns of the error test (algebraic ones excluded). */
static double norm_err(const bdf *b, const double *v) {
  double s = 0;
  for (int i = 0; i < b->n; i++) {
    double e = v[i] * b->ewte[i];
    s += e * e;
  }
  return b->nmask ? sqrt(s / b->nmask) : 0;
}

/* The weights of x[i]; ewte is ewt with the algebraic unknowns' weights set to 0, so the error
 * norms need no mask test. */
static void set_weights(bdf *b) {
  for (int i = 0; i < b->n; i++) {
    double w = 1.0 / (b->rtol * fabs(b->x[i]) + b->atol);
    b->ewt[i] = w;
    b->ewte[i] = w * b->emask[i];
  }
  b->wvalid = 1;
}

/* ---- life cycle ----------------------------------------------------------------------------- */

/* Before the first step the history is phi[0] = x, phi[1] = h*xd with psi[0] = h, as if the
 * solution had been moving at xd for one step of the size about to be tried. */
static void set_first_step(bdf *b, double h) {
  b->hh = h;
  b->psi[0] = h;
  for (int i = 0; i < b->n; i++) b->phi[1][i] = h * b->xd[i];
}

/* Forgets the history: the next step is a first step at order 1 from (tn, x, xd). */
static void reset_history(bdf *b, double t, double h) {
  memcpy(b->phi[0], b->x, (size_t)b->n * sizeof(double));
  b->tn = t;
  b->kk = 1;
  b->kused = 0;
  b->hused = 0;
  b->ns = 0;
  b->phase = 0;
  b->nst = 0;
  b->force_setup = 1;
  b->ss = 20;
  b->cj = b->cjlast = 0;
  if (h <= 0) h = b->h0;
  if (h > b->hmax) h = b->hmax;
  if (h > 0)
    set_first_step(b, h);
  else
    b->hh = 0; /* chosen by the first bdf_step, which knows tstop */
}

bdf *bdf_new(const bdf_problem *p, const bdf_opts *o) {
  bdf *b = xcalloc(1, sizeof *b);
  b->p = *p;
  b->n = p->n;
  b->rtol = o && o->rtol > 0 ? o->rtol : 1e-6;
  b->atol = o && o->atol > 0 ? o->atol : 1e-9;
  b->hmax = o && o->hmax > 0 ? o->hmax : HUGE_VAL;
  b->hmin = o && o->hmin > 0 ? o->hmin : 0;
  b->h0 = o && o->h0 > 0 ? o->h0 : 0;
  b->maxord = o && o->maxord > 0 ? o->maxord : MAXORD;
  if (b->maxord > MAXORD) b->maxord = MAXORD;
  b->nmask = b->n;
  if (p->err_mask) {
    b->nmask = 0;
    for (int i = 0; i < b->n; i++) b->nmask += p->err_mask[i] != 0;
  }

  /* One block for every vector: maxord+1 differences and 10 work vectors. */
  int nvec = b->maxord + 1 + 11;
  size_t n = b->n > 0 ? (size_t)b->n : 1;
  double *blk = xcalloc(n * (size_t)nvec, sizeof(double));
  for (int j = 0; j <= b->maxord; j++) b->phi[j] = blk + n * (size_t)j;
  double **work[] = {&b->x, &b->xd, &b->xn, &b->xdn, &b->xpred, &b->xdpred, &b->ee, &b->r, &b->ewt, &b->ewte, &b->emask};
  for (int j = 0; j < 11; j++) *work[j] = blk + n * (size_t)(b->maxord + 1 + j);
  for (int i = 0; i < b->n; i++) b->emask[i] = !p->err_mask || p->err_mask[i] ? 1.0 : 0.0;
  reset_history(b, 0, 0); /* a valid state even before bdf_init: at rest at t = 0 */
  return b;
}

void bdf_free(bdf *b) {
  if (!b) return;
  free(b->phi[0]);
  free(b);
}

void bdf_set_err_mask(bdf *b, const unsigned char *mask) {
  for (int i = 0; i < b->n; i++) b->emask[i] = !mask || mask[i] ? 1.0 : 0.0;
  b->wvalid = 0;
}

void bdf_init(bdf *b, double t, const double *x, const double *xd, double h) {
  memcpy(b->x, x, (size_t)b->n * sizeof(double));
  memcpy(b->xd, xd, (size_t)b->n * sizeof(double));
  b->wvalid = 0;
  reset_history(b, t, h);
}

/* IDA's starting step: 0.001 of the distance to go, but small enough that the first order-1
 * step moves the solution by at most half its error weight. */
static double initial_step(bdf *b, double tstop) {
  double h = 1e-3 * (tstop - b->tn);
  double xdnorm = norm_err(b, b->xd);
  if (xdnorm * h > 0.5) h = 0.5 / xdnorm;
  if (h > b->hmax) h = b->hmax;
  return h;
}

/* ---- one step -------------------------------------------------------------------------------- */

/* Coefficients of the step hh at order kk from psi (the distances back to the previous points),
 * and phi rescaled to the new step (phi* = beta*phi). While step and order stay fixed for k+1
 * steps the coefficients do not change and are not recomputed. */
static void set_coeffs(bdf *b) {
  int k = b->kk;
  if (b->hh != b->hused || k != b->kused) b->ns = 0;
  b->ns = b->ns + 1 < b->kused + 2 ? b->ns + 1 : b->kused + 2;
  if (k + 1 >= b->ns) {
    double h = b->hh, t1 = h;
    b->beta[0] = b->alpha[0] = b->sigma[0] = 1;
    b->gamma[0] = 0;
    for (int i = 1; i <= k; i++) {
      double t2 = b->psi[i - 1];
      b->psi[i - 1] = t1;
      b->beta[i] = b->beta[i - 1] * b->psi[i - 1] / t2;
      t1 = t2 + h;
      b->alpha[i] = h / t1;
      b->sigma[i] = i * b->sigma[i - 1] * b->alpha[i];
      b->gamma[i] = b->gamma[i - 1] + b->alpha[i - 1] / h;
    }
    b->psi[k] = t1;
  }
  double alphas = 0, alpha0 = 0;
  for (int i = 0; i < k; i++) {
    alphas -= 1.0 / (i + 1);
    alpha0 -= b->alpha[i];
  }
  b->cjlast = b->cj;
  b->cj = -alphas / b->hh;
  /* The error constant of the variable-coefficient formula; never below the fixed-step one. */
  b->ck = fabs(b->alpha[k] + alphas - alpha0);
  if (b->ck < b->alpha[k]) b->ck = b->alpha[k];
  /* phi[j] for j >= ns is rescaled by beta[j] in predict's pass over the vectors */
}

/* Undoes set_coeffs after a rejected step. psi is restored from the copy taken before the step,
 * so the interpolant of the last accepted step stays valid even if the run ends here. */
static void restore(bdf *b) {
  memcpy(b->psi, b->psi_saved, sizeof b->psi);
  /* predict applied phi[j] *= beta[j] for j >= ns */
  for (int j = b->ns; j <= b->kk; j++)
    for (int i = 0; i < b->n; i++) b->phi[j][i] /= b->beta[j];
}

#if defined(__GNUC__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define ALWAYS_INLINE inline
#endif

/* One pass over the vectors: the rescaling of set_coeffs (phi[j] *= beta[j] for j >= ns), the
 * predictor x_pred = sum phi[j], xd_pred = sum gamma[j]*phi[j], and the corrector's start
 * (ee = 0, xn = x_pred, xdn = xd_pred). Written for a constant order K (and for rescaling or
 * not), so the compiler unrolls the sums over j and vectorises over i. */
static ALWAYS_INLINE void predict_k(bdf *b, const int K, const int scale) {
  int n = b->n, ns = b->ns;
  double be1 = 1 >= ns ? b->beta[1] : 1, be2 = 2 >= ns ? b->beta[2] : 1, be3 = 3 >= ns ? b->beta[3] : 1;
  double be4 = 4 >= ns ? b->beta[4] : 1, be5 = 5 >= ns ? b->beta[5] : 1;
  double g1 = b->gamma[1], g2 = K >= 2 ? b->gamma[2] : 0, g3 = K >= 3 ? b->gamma[3] : 0;
  double g4 = K >= 4 ? b->gamma[4] : 0, g5 = K >= 5 ? b->gamma[5] : 0;
  const double *restrict p0 = b->phi[0];
  double *restrict p1 = b->phi[1], *restrict p2 = K >= 2 ? b->phi[2] : NULL;
  double *restrict p3 = K >= 3 ? b->phi[3] : NULL, *restrict p4 = K >= 4 ? b->phi[4] : NULL;
  double *restrict p5 = K >= 5 ? b->phi[5] : NULL;
  double *restrict xp = b->xpred, *restrict xdp = b->xdpred, *restrict xn = b->xn, *restrict xdn = b->xdn;
  double *restrict ee = b->ee;
  for (int i = 0; i < n; i++) {
    double v1 = p1[i], v2 = 0, v3 = 0, v4 = 0, v5 = 0;
    if (K >= 2) v2 = p2[i];
    if (K >= 3) v3 = p3[i];
    if (K >= 4) v4 = p4[i];
    if (K >= 5) v5 = p5[i];
    if (scale) {
      v1 *= be1;
      p1[i] = v1;
      if (K >= 2) p2[i] = v2 *= be2;
      if (K >= 3) p3[i] = v3 *= be3;
      if (K >= 4) p4[i] = v4 *= be4;
      if (K >= 5) p5[i] = v5 *= be5;
    }
    double x = p0[i] + v1, xd = g1 * v1;
    if (K >= 2) x += v2, xd += g2 * v2;
    if (K >= 3) x += v3, xd += g3 * v3;
    if (K >= 4) x += v4, xd += g4 * v4;
    if (K >= 5) x += v5, xd += g5 * v5;
    xp[i] = x;
    xdp[i] = xd;
    xn[i] = x;
    xdn[i] = xd;
    ee[i] = 0;
  }
}

static void predict(bdf *b) {
  int sc = b->ns <= b->kk;
  switch (b->kk * 2 + sc) {
    case 2: predict_k(b, 1, 0); break;
    case 3: predict_k(b, 1, 1); break;
    case 4: predict_k(b, 2, 0); break;
    case 5: predict_k(b, 2, 1); break;
    case 6: predict_k(b, 3, 0); break;
    case 7: predict_k(b, 3, 1); break;
    case 8: predict_k(b, 4, 0); break;
    case 9: predict_k(b, 4, 1); break;
    case 10: predict_k(b, 5, 0); break;
    default: predict_k(b, 5, 1); break;
  }
}

static int residual(bdf *b, double t) {
  b->st.residuals++;
  return b->p.residual(b->p.user, t, b->xn, b->xdn, b->r);
}

/* Newton iterations from the predictor with the current matrix. */
static int newton(bdf *b, double t) {
  int n = b->n;
  /* A matrix made for cjold is a matrix for cj with its d/dxd part off by cj/cjold; the factor
   * 2/(1 + cj/cjold) is the scaling that best compensates on stiff components (as in IDA). */
  double scale = b->cj != b->cjold ? 2.0 / (1.0 + b->cj / b->cjold) : 1.0;
  double cj = b->cj, nscale = -scale;
  double *r = b->r, *ee = b->ee, *xn = b->xn, *xdn = b->xdn, *xp = b->xpred, *xdp = b->xdpred, *w = b->ewt;
  for (int m = 0; m < NEWTON_MAXIT; m++) {
    /* J*d = r, and the update is -d (scaled): one pass applies it and takes its norm */
    if (b->p.solve(b->p.user, r)) return FAIL_SETUP;
    b->st.newton_iters++;
    double s2 = 0;
    for (int i = 0; i < n; i++) {
      double d = nscale * r[i], e = ee[i] + d, wd = d * w[i];
      ee[i] = e;
      xn[i] = xp[i] + e;
      xdn[i] = xdp[i] + cj * e;
      s2 += wd * wd;
    }
    double del = n ? sqrt(s2 / n) : 0;
    if (!isfinite(del)) return FAIL_CONV;
    if (m == 0) {
      b->oldnrm = del;
      if (del <= 1e-4 * EPCON) return FAIL_NONE;
    } else {
      double rate = m == 1 ? del / b->oldnrm : pow(del / b->oldnrm, 1.0 / m);
      if (rate > RATEMAX) return FAIL_CONV;
      b->ss = rate / (1.0 - rate);
    }
    /* ss*del estimates the distance still to go to the converged value. */
    if (b->ss * del <= EPCON) return FAIL_NONE;
    if (m + 1 < NEWTON_MAXIT && residual(b, t)) return FAIL_RES;
  }
  return FAIL_CONV;
}

/* Corrector: Newton with the old matrix when cj is close to its cj, else with a new one; a
 * failure with an old matrix is retried once with a fresh one before the step is given up. */
static int corrector(bdf *b, double t) {
  int n = b->n;
  int fresh = b->force_setup;
  if (!fresh) {
    double ratio = b->cj / b->cjold;
    if (ratio < 0.6 || ratio > 1.0 / 0.6) fresh = 1;
  }
  /* A new step size makes the last rate estimate stale: demand a second iteration. */
  if (b->cj != b->cjlast) b->ss = 100;
  for (int pass = 0;; pass++) {
    if (pass) { /* predict left the start in place for the first pass */
      memset(b->ee, 0, (size_t)n * sizeof(double));
      memcpy(b->xn, b->xpred, (size_t)n * sizeof(double));
      memcpy(b->xdn, b->xdpred, (size_t)n * sizeof(double));
    }
    if (residual(b, t)) return FAIL_RES;
    if (fresh) {
      b->st.setups++;
      if (b->p.setup(b->p.user, t, b->xn, b->xdn, b->cj)) {
        b->force_setup = 1;
        return FAIL_SETUP;
      }
      b->cjold = b->cj;
      b->ss = 20;
      b->force_setup = 0;
    }
    int rc = newton(b, t);
    if (rc == FAIL_NONE || fresh) return rc;
    fresh = 1;
  }
}

/* Local error test of the order-k step, and the error estimates at orders k-1 and k-2 that
 * decide whether to lower the order. */
static int error_test(bdf *b) {
  int k = b->kk, n = b->n;
  /* one pass for the norms of ee, phi[k] + ee, phi[k] + phi[k-1] + ee and (for complete_step's
   * choice of order) ee - phi[k+1] */
  double s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  const double *ee = b->ee, *w = b->ewte;
  const double *pk = b->phi[k], *pk1 = k > 1 ? b->phi[k - 1] : b->phi[0];
  const double *pkp = k < b->maxord ? b->phi[k + 1] : b->phi[0];
  for (int i = 0; i < n; i++) {
    double e = ee[i] * w[i], a = e + pk[i] * w[i], c = a + pk1[i] * w[i], d = e - pkp[i] * w[i];
    s0 += e * e;
    s1 += a * a;
    s2 += c * c;
    s3 += d * d;
  }
  double nm = b->nmask ? (double)b->nmask : 1.0;
  double enorm = b->nmask ? sqrt(s0 / nm) : 0;
  b->nrm_kp1 = k < b->maxord && b->nmask ? sqrt(s3 / nm) : 0;
  b->err_k = b->sigma[k] * enorm;
  b->terr_k = (k + 1) * b->err_k;
  b->knew = k;
  b->err_km1 = b->terr_km1 = 0;
  if (k > 1) {
    b->err_km1 = b->sigma[k - 1] * (b->nmask ? sqrt(s1 / nm) : 0);
    b->terr_km1 = k * b->err_km1;
    if (k > 2) {
      double terr_km2 = (k - 1) * b->sigma[k - 2] * (b->nmask ? sqrt(s2 / nm) : 0);
      if (fmax(b->terr_km1, terr_km2) <= b->terr_k) b->knew = k - 1;
    } else if (b->terr_km1 <= 0.5 * b->terr_k) {
      b->knew = k - 1;
    }
  }
  return b->ck * enorm <= 1.0;
}

/* One pass after an accepted step of order K: phi[K+1] = ee (when K < maxord: top), phi[K] += ee,
 * phi[j] += phi[j+1] downwards, phi[0] = x_n+1 (the corrected value rather than the sum, so x,
 * phi and the interpolant agree exactly at t_n+1), and the error weights of x_n+1 for the next
 * step. */
static ALWAYS_INLINE void update_k(bdf *b, const int K, const int top) {
  int n = b->n;
  double rtol = b->rtol, atol = b->atol;
  double *restrict p0 = b->phi[0], *restrict p1 = b->phi[1], *restrict p2 = K + top >= 2 ? b->phi[2] : NULL;
  double *restrict p3 = K + top >= 3 ? b->phi[3] : NULL, *restrict p4 = K + top >= 4 ? b->phi[4] : NULL;
  double *restrict p5 = K + top >= 5 ? b->phi[5] : NULL;
  const double *restrict ee = b->ee, *restrict xn = b->xn, *restrict em = b->emask;
  double *restrict w = b->ewt, *restrict we = b->ewte;
  for (int i = 0; i < n; i++) {
    double e = ee[i], v;
    if (top) {
      if (K == 1) p2[i] = e;
      if (K == 2) p3[i] = e;
      if (K == 3) p4[i] = e;
      if (K == 4) p5[i] = e;
    }
    v = e;
    if (K >= 5) p5[i] = v += p5[i];
    if (K >= 4) p4[i] = v += p4[i];
    if (K >= 3) p3[i] = v += p3[i];
    if (K >= 2) p2[i] = v += p2[i];
    p1[i] = v + p1[i];
    double xi = xn[i];
    p0[i] = xi;
    double wi = 1.0 / (rtol * fabs(xi) + atol);
    w[i] = wi;
    we[i] = wi * em[i];
  }
}

static void update_history(bdf *b) {
  int top = b->kused < b->maxord;
  switch (b->kused * 2 + top) {
    case 2: update_k(b, 1, 0); break;
    case 3: update_k(b, 1, 1); break;
    case 4: update_k(b, 2, 0); break;
    case 5: update_k(b, 2, 1); break;
    case 6: update_k(b, 3, 0); break;
    case 7: update_k(b, 3, 1); break;
    case 8: update_k(b, 4, 0); break;
    case 9: update_k(b, 4, 1); break;
    case 10: update_k(b, 5, 0); break;
    default: update_k(b, 5, 1); break;
  }
  b->wvalid = 1;
}

/* After an accepted step: choose order and step for the next one, then fold the correction
 * into the history. */
static void complete_step(bdf *b) {
  b->nst++;
  b->st.steps++;
  int kdiff = b->kk - b->kused;
  b->kused = b->kk;
  b->hused = b->hh;
  b->st.order = b->kused;
  b->st.h = b->hused;

  if (b->knew == b->kk - 1 || b->kk == b->maxord) b->phase = 1;
  if (b->phase == 0) {
    /* Starting phase: raise order and double the step until the error says stop. */
    if (b->nst > 1) {
      b->kk++;
      b->hh *= 2;
    }
  } else {
    enum { UNSET, LOWER, MAINTAIN, RAISE } action = UNSET;
    double err_kp1 = 0;
    if (b->knew == b->kk - 1)
      action = LOWER;
    else if (b->kk == b->maxord)
      action = MAINTAIN;
    else if (b->kk + 1 >= b->ns || kdiff == 1)
      action = MAINTAIN; /* phi[k+1] does not yet hold a comparable difference */
    if (action == UNSET) {
      double terr_kp1 = b->nrm_kp1; /* the norm of ee - phi[k+1], from error_test */
      err_kp1 = terr_kp1 / (b->kk + 2);
      if (b->kk == 1)
        action = terr_kp1 >= 0.5 * b->terr_k ? MAINTAIN : RAISE;
      else if (b->terr_km1 <= fmin(b->terr_k, terr_kp1))
        action = LOWER;
      else
        action = terr_kp1 >= b->terr_k ? MAINTAIN : RAISE;
    }
    double err_knew = b->err_k;
    if (action == RAISE) {
      b->kk++;
      err_knew = err_kp1;
    } else if (action == LOWER) {
      b->kk--;
      err_knew = b->err_km1;
    }
    /* Change the step only for a real gain: up by 2 when 2 is possible, down to [0.5, 0.9]. */
    /* r = x^(-1/(k+1)) decides only at r >= 2 (x <= 2^-(k+1)) and r <= 1 (x >= 1): the power
     * itself is needed only for the second */
    double x = 2.0 * err_knew + 1e-4;
    if (x <= ldexp(1.0, -(b->kk + 1)))
      b->hh *= 2.0;
    else if (x >= 1.0)
      b->hh *= fmax(0.5, fmin(0.9, pow(x, -1.0 / (b->kk + 1))));
  }
  if (b->hh > b->hmax) b->hh = b->hmax;

  update_history(b);

  double *s = b->x;
  b->x = b->xn;
  b->xn = s;
  s = b->xd;
  b->xd = b->xdn;
  b->xdn = s;
}

static int fail_status(int why) {
  switch (why) {
    case FAIL_ERR:
      return BDF_ERR_FAIL;
    case FAIL_RES:
      return BDF_RES_FAIL;
    case FAIL_SETUP:
      return BDF_SETUP_FAIL;
    default:
      return BDF_CONV_FAIL;
  }
}

/* One accepted step, retried after rejections. tstop <= t_n is not an error: no step is taken. A
 * run ends after MAXFAIL rejections of one kind on one step (the status names the cause), or
 * when h falls below hmin (BDF_ERR_FAIL after error-test failures, else BDF_TOO_SMALL). */
int bdf_step(bdf *b, double tstop, double *t) {
  *t = b->tn;
  if (!(tstop > b->tn)) return BDF_OK; /* already there: nothing to do */
  if (!b->wvalid) set_weights(b);
  if (b->hh <= 0) set_first_step(b, initial_step(b, tstop));
  /* Default: steps so small that t + h barely differs from t in floating point. */
  double hmin = b->hmin > 0 ? b->hmin : 1e-14 * fabs(b->tn);
  memcpy(b->psi_saved, b->psi, sizeof b->psi);

  int nef = 0, ncf = 0;
  for (;;) {
    /* Land on tstop exactly rather than pass it or stop just short of it. */
    int land = 0;
    double togo = tstop - b->tn;
    if (b->hh * (1 + LAND_SLACK) >= togo && togo <= b->hmax) {
      b->hh = togo;
      land = 1;
    }
    if (b->nst == 0) set_first_step(b, b->hh);
    double tnew = land ? tstop : b->tn + b->hh;

    set_coeffs(b);
    predict(b);
    int why = corrector(b, tnew);
    if (why == FAIL_NONE && !error_test(b)) why = FAIL_ERR;
    if (why == FAIL_NONE) {
      complete_step(b);
      b->tn = tnew;
      *t = tnew;
      return BDF_OK;
    }

    /* Rejected: undo, then retry smaller (and lower the order after error-test failures). */
    restore(b);
    b->st.rejected++;
    b->phase = 1;
    double rr;
    if (why == FAIL_ERR) {
      b->st.err_fails++;
      if (++nef >= MAXFAIL) return BDF_ERR_FAIL;
      if (nef == 1) {
        double err_knew = b->knew == b->kk ? b->err_k : b->err_km1;
        b->kk = b->knew;
        rr = 0.9 * pow(2.0 * err_knew + 1e-4, -1.0 / (b->kk + 1));
        rr = fmax(0.25, fmin(0.9, rr));
      } else if (nef == 2) {
        b->kk = b->knew;
        rr = 0.25;
      } else {
        b->kk = 1; /* repeated failures: the history is not to be trusted */
        rr = 0.25;
      }
    } else {
      b->st.conv_fails++;
      if (++ncf >= MAXFAIL) return fail_status(why);
      rr = 0.25;
    }
    b->hh *= rr;
    if (b->hh < hmin) return why == FAIL_ERR ? BDF_ERR_FAIL : BDF_TOO_SMALL;
  }
}

/* ---- output ----------------------------------------------------------------------------------- */

/* The polynomial through the last kused+1 points, written in the divided differences phi. */
void bdf_interp(const bdf *b, double t, double *x, double *xd) {
  int n = b->n;
  size_t sz = (size_t)n * sizeof(double);
  if (t == b->tn) {
    if (x) memcpy(x, b->x, sz);
    if (xd) memcpy(xd, b->xd, sz);
    return;
  }
  if (b->nst == 0) { /* no step yet: the line through x with slope xd */
    if (x)
      for (int i = 0; i < n; i++) x[i] = b->x[i] + (t - b->tn) * b->xd[i];
    if (xd) memcpy(xd, b->xd, sz);
    return;
  }
  double delt = t - b->tn, c = 1, d = 0, gam = delt / b->psi[0];
  if (x) memcpy(x, b->phi[0], sz);
  if (xd) memset(xd, 0, sz);
  for (int j = 1; j <= b->kused; j++) {
    d = d * gam + c / b->psi[j - 1];
    c = c * gam;
    gam = (delt + b->psi[j - 1]) / b->psi[j];
    const double *ph = b->phi[j];
    if (x)
      for (int i = 0; i < n; i++) x[i] += c * ph[i];
    if (xd)
      for (int i = 0; i < n; i++) xd[i] += d * ph[i];
  }
}

void bdf_interp_some(const bdf *b, double t, const int *idx, int m, double *x, double *xd) {
  if (t == b->tn || b->nst == 0) {
    for (int k = 0; k < m; k++) {
      int i = idx[k];
      x[i] = b->x[i] + (t - b->tn) * b->xd[i];
      xd[i] = b->xd[i];
    }
    return;
  }
  double delt = t - b->tn, c[MAXORD + 2], d[MAXORD + 2], cc = 1, dd = 0, gam = delt / b->psi[0];
  for (int j = 1; j <= b->kused; j++) {
    dd = dd * gam + cc / b->psi[j - 1];
    cc = cc * gam;
    gam = (delt + b->psi[j - 1]) / b->psi[j];
    c[j] = cc;
    d[j] = dd;
  }
  for (int k = 0; k < m; k++) {
    int i = idx[k];
    double xv = b->phi[0][i], dv = 0;
    for (int j = 1; j <= b->kused; j++) {
      xv += c[j] * b->phi[j][i];
      dv += d[j] * b->phi[j][i];
    }
    x[i] = xv;
    xd[i] = dv;
  }
}

const double *bdf_x(const bdf *b) { return b->x; }
const double *bdf_xd(const bdf *b) { return b->xd; }
double bdf_t(const bdf *b) { return b->tn; }
const bdf_stats *bdf_get_stats(const bdf *b) { return &b->st; }
