/* linsolve.h — sparse LU through KLU (SuiteSparse): analyse the pattern once, factor, then
 * refactor with the same pivot order for new values while the pivots stay sound. */
#ifndef MPSIM_LINSOLVE_H
#define MPSIM_LINSOLVE_H

typedef struct linsolve linsolve;

/* The pattern (compressed sparse columns, n x n) is referenced, not copied. */
linsolve *ls_new(int n, const int *colptr, const int *rowind);
void ls_free(linsolve *ls);
/* Factors the matrix with values vals (same pattern). Returns 0, or 1 when it is singular; then
 * *bad_col is the column (unknown) where it failed. */
int ls_factor(linsolve *ls, const double *vals, int *bad_col);
/* Solves A x = b in place with the last factors. */
void ls_solve(linsolve *ls, double *b);
long ls_factor_count(const linsolve *ls);   /* full factorisations */
long ls_refactor_count(const linsolve *ls); /* refactorisations with the kept pivot order */

#endif
