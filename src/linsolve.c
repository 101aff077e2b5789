/* linsolve.c — KLU behind linsolve.h. klu_analyze runs once per pattern; klu_factor picks pivots
 * the first time; later values go through klu_refactor (no pivoting, much cheaper) unless its
 * reciprocal pivot growth shows the old pivots went bad, in which case we factor afresh. */
#include "linsolve.h"

#include <klu.h>
#include <math.h>
#include <stdlib.h>

#include "util.h"

struct linsolve {
  int n;
  int *colptr, *rowind;
  klu_common common;
  klu_symbolic *sym;
  klu_numeric *num;
  long factors, refactors;
};

linsolve *ls_new(int n, const int *colptr, const int *rowind) {
  linsolve *ls = xcalloc(1, sizeof *ls);
  ls->n = n;
  ls->colptr = (int *)colptr;
  ls->rowind = (int *)rowind;
  klu_defaults(&ls->common);
  ls->common.halt_if_singular = 1;
  if (n > 0) ls->sym = klu_analyze(n, ls->colptr, ls->rowind, &ls->common);
  return ls;
}

void ls_free(linsolve *ls) {
  if (!ls) return;
  if (ls->num) klu_free_numeric(&ls->num, &ls->common);
  if (ls->sym) klu_free_symbolic(&ls->sym, &ls->common);
  free(ls);
}

static int fresh_factor(linsolve *ls, double *vals, int *bad_col) {
  if (ls->num) klu_free_numeric(&ls->num, &ls->common);
  ls->num = klu_factor(ls->colptr, ls->rowind, vals, ls->sym, &ls->common);
  ls->factors++;
  if (!ls->num || ls->common.status != KLU_OK) {
    if (bad_col) *bad_col = ls->common.singular_col < ls->n ? ls->common.singular_col : 0;
    if (ls->num) klu_free_numeric(&ls->num, &ls->common);
    ls->num = NULL;
    return 1;
  }
  return 0;
}

int ls_factor(linsolve *ls, const double *vals, int *bad_col) {
  if (ls->n == 0) return 0;
  if (!ls->sym) {
    if (bad_col) *bad_col = 0;
    return 1;
  }
  double *v = (double *)vals;
  if (ls->num) {
    ls->refactors++;
    if (klu_refactor(ls->colptr, ls->rowind, v, ls->sym, ls->num, &ls->common) && ls->common.status == KLU_OK &&
        klu_rgrowth(ls->colptr, ls->rowind, v, ls->sym, ls->num, &ls->common) && ls->common.rgrowth > 1e-10 &&
        klu_rcond(ls->sym, ls->num, &ls->common) && ls->common.rcond > 1e-14)
      return 0;
  }
  return fresh_factor(ls, v, bad_col);
}

void ls_solve(linsolve *ls, double *b) {
  if (ls->n == 0 || !ls->num) return;
  klu_solve(ls->sym, ls->num, ls->n, 1, b, &ls->common);
}

long ls_factor_count(const linsolve *ls) { return ls->factors; }
long ls_refactor_count(const linsolve *ls) { return ls->refactors; }
