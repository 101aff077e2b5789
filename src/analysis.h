/* analysis.h — the static and transient analyses over a formulated system (analyses.md 2).
 *
 * dc_*   static analysis: damped Newton on F(t, x, 0) = 0, then gmin stepping, then source
 *        stepping; unknowns the static equations leave undetermined keep their initial value.
 * tran_* transient analysis: consistent initial values, the BDF integrator stepping from one
 *        known discontinuity (breakpoint) to the next, output rows from its interpolant.
 */
#ifndef MPSIM_ANALYSIS_H
#define MPSIM_ANALYSIS_H

#include "form.h"
#include "linsolve.h"
#include "results.h"

/* A run's context: the system, its sparse solver, diagnostics and what is counted. */
typedef struct mp_run {
  mp_system *s;
  linsolve *ls;           /* for the transient Jacobian pattern */
  mp_diags *d;
  int quiet;
  double rtol, atol;      /* command-line overrides (0: none) */
  int slide_sets;         /* sliding-mode set systems kept at once (0: the default, 32; tests set fewer) */
  const char *sweep_name; /* in one run of a SWEEP: the parameter, and its value, for messages */
  double sweep_value;
} mp_run;

/* Static analysis at time t from the start values x (length n), which it overwrites with the
 * solution; unknowns the static equations leave undetermined keep their start values (a note
 * names them). Returns 0, or 1 after a numerical failure described in *msg (malloc'ed). */
int dc_solve(mp_run *r, double t, double *x, mp_stats *st, char **msg);

/* Item programs: the values of a section's items from the current solution. */
typedef struct item_prog {
  int n;
  xprog *prog;
  double *out;
  /* the unknowns the items read (directly or as derivatives), when they read nothing else but
   * time and constants: rows then need only these (-1 count: they read definitions too) */
  int nread;
  int *read;
} item_prog;

item_prog *items_compile(mp_system *s, const m_item *items, int n);
void items_free(item_prog *ip);
/* Evaluates the items at time t for solution (x, xd): out has ip->n values. */
void items_eval(mp_system *s, item_prog *ip, double t, const double *x, const double *xd);

/* The transient analysis of a section into table t (columns: time, then the items). With fitems and
 * four (the section has FOURIER) also the Fourier coefficients of those items over the last period
 * into four (columns h, freq, then |item|, arg(item) per item; rows h = 0..n, then the THD row
 * with h = NaN). Returns 0, or 1 after a numerical failure (the rows so far stay in t;
 * t->failed and t->message are set). */
int tran_run(mp_run *r, const m_section *sec, item_prog *items, mp_table *t, item_prog *fitems, mp_table *four);

#endif
