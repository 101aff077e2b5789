/* slide.h — sliding modes (Filippov) for the transient analysis.
 *
 * When the solution reaches a switching function g = 0 whose two branches both push it back
 * onto the surface, neither branch is consistent and the solution slides along g = 0. Filippov's
 * solution there replaces the discontinuous expression by a convex combination of its two
 * branches with a new unknown: sgn(g) by sigma in [-1, 1], a comparison or stp(g) by
 * (1 +- sigma)/2, if(c(g), a, b) by c'*a + (1 - c')*b; the extra equation g(x) = 0 keeps the
 * solution on the surface and determines sigma (the equivalent value).
 *
 * slide_build() makes that augmented system once per switching function: unknowns 0..n-1 are
 * those of the original system (same variables, same meaning), unknown n is sigma, equations
 * 0..n-1 are the original residuals with the substitution, equation n is
 *
 *     w*g(x) + (1 - w)*(sigma - sigma_b) = 0
 *
 * with w and sigma_b two values the caller sets in the system's value array: w = 1 is the
 * sliding system, w = 0 holds sigma at sigma_b = +-1, i.e. the original system with the branch
 * forced (used right after leaving the surface, while g is still too close to 0 for its sign to
 * choose the branch). The Jacobian pattern covers both, so one KLU analysis serves both.
 */
#ifndef MPSIM_SLIDE_H
#define MPSIM_SLIDE_H

#include "form.h"
#include "linsolve.h"

typedef struct slide_sys {
  mp_system *a;         /* the augmented system (n + 1 unknowns); owns everything in it */
  linsolve *ls;         /* its sparse LU */
  xnode *g;             /* the switching function */
  xprog *gprog;         /* g, evaluated on a->vals */
  int var_w, var_sb;    /* the value-array slots of w and sigma_b */
} slide_sys;

/* The switching function behind a mode expression of tran.c (sgn(g), a comparison of g, or
 * `c != 0` of such a comparison), or NULL when the mode is not one a sliding mode can follow. */
xnode *slide_switching_fn(xpool *p, xnode *mode);

/* Replaces in e every expression that jumps with the sign of g by its convex combination in
 * sigma (see above); memo (xpool_count(p) entries at the time of the first call, zeroed) keeps
 * what was done, so a set of expressions is rewritten with shared subexpressions. Expressions
 * that do not depend on the sign of g come back unchanged (the same node). */
xnode *slide_subst(xpool *p, xnode *e, xnode *g, xnode *sigma, xnode **memo, int nmemo);

/* The augmented system of s for switching function g. Returns NULL when no residual of s jumps
 * with the sign of g (nothing to slide on). */
slide_sys *slide_build(mp_system *s, xnode *g);
void slide_free(slide_sys *ss);

/* g at the solution (x, xd) of the augmented system, at time t. */
double slide_g(slide_sys *ss, double t, const double *x, const double *xd);

#endif
