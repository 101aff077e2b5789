/* slide.h — sliding modes (Filippov) for the transient analysis.
 *
 * When the solution reaches a switching function g = 0 whose two branches both push it back
 * onto the surface, neither branch is consistent and the solution slides along g = 0. Filippov's
 * solution there replaces the discontinuous expression by a convex combination of its two
 * branches with a new unknown: sgn(g) by sigma in [-1, 1], a comparison or stp(g) by
 * (1 +- sigma)/2, if(c(g), a, b) by c'*a + (1 - c')*b; the extra equation g(x) = 0 keeps the
 * solution on the surface and determines sigma (the equivalent value).
 *
 * slide_build() makes that augmented system once per set of switching functions g_0 .. g_(k-1)
 * followed at the same time (two blocks with dry friction can both stick): unknowns 0..n-1 are
 * those of the original system (same variables, same meaning), unknown n + i is sigma_i,
 * equations 0..n-1 are the original residuals with every substitution, equation n + i is
 *
 *     w_i*g_i(x) + (1 - w_i)*(sigma_i - sigma_b_i) = 0
 *
 * with w_i and sigma_b_i two values the caller sets in the system's value array: w_i = 1 slides
 * on g_i, w_i = 0 holds sigma_i at sigma_b_i = +-1, i.e. the original expression with its branch
 * forced (used right after leaving the surface, while g_i is still too close to 0 for its sign to
 * choose the branch). The Jacobian pattern covers both, so one KLU analysis serves every choice.
 */
#ifndef MPSIM_SLIDE_H
#define MPSIM_SLIDE_H

#include "form.h"
#include "linsolve.h"

#define SLIDE_MAX 64 /* sliding modes followed at the same time, at most (SLIDE_MAX_TEXT in words) */
#define SLIDE_MAX_TEXT "64"

typedef struct slide_sys {
  mp_system *a;             /* the augmented system (n + k unknowns); owns everything in it */
  linsolve *ls;             /* its sparse LU */
  int n, k;                 /* the original unknowns; the switching functions */
  xnode *g[SLIDE_MAX];      /* the switching functions */
  xprog *gprog;             /* g_0 .. g_(k-1), evaluated on a->vals */
  int var_w[SLIDE_MAX], var_sb[SLIDE_MAX]; /* the value-array slots of w_i and sigma_b_i */
} slide_sys;

/* The switching function behind a mode expression of tran.c (sgn(g), a comparison of g, or
 * `c != 0` of such a comparison), or NULL when the mode is not one a sliding mode can follow. */
xnode *slide_switching_fn(xpool *p, xnode *mode);

/* Replaces in e every expression that jumps with the sign of g by its convex combination in
 * sigma (see above); memo (xpool_count(p) entries at the time of the first call, zeroed) keeps
 * what was done, so a set of expressions is rewritten with shared subexpressions. Expressions
 * that do not depend on the sign of g come back unchanged (the same node). */
xnode *slide_subst(xpool *p, xnode *e, xnode *g, xnode *sigma, xnode **memo, int nmemo);

/* Whether some residual of s jumps with the sign of g (there is something to slide on). */
int slide_affects(mp_system *s, xnode *g);

/* The augmented system of s for the switching functions g[0..k) (1 <= k <= SLIDE_MAX), each of
 * which slide_affects. */
slide_sys *slide_build(mp_system *s, xnode *const *g, int k);
void slide_free(slide_sys *ss);

/* g_0 .. g_(k-1) at the solution (x, xd) of the augmented system, at time t, into out. */
void slide_g(slide_sys *ss, double t, const double *x, const double *xd, double *out);

#endif
