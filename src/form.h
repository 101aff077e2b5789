/* form.h — the extended nodal formulation (analyses.md section 1).
 *
 * form_build() turns a flat model into the implicit system F(t, x, x') = 0: it chooses the
 * unknowns (node across variables, the through variables that must or may be read, block outputs
 * and the internal states of BT blocks, SYSVARs, definitions that equations read), writes one
 * residual expression per equation, checks the structure in the model's words, and compiles the
 * residuals and all their partial derivatives into one flat program. The sparse pattern of the
 * Jacobian dF/dx + cj*dF/dx' is fixed here; form_eval() fills it for given (t, x, x', cj).
 *
 * Values live in one array `vals` indexed by the expression variables of the model (and of the
 * internal BT states appended after them): unknown k sits at vals[unk_var[k]], its derivative at
 * vals[unk_dvar[k]]. Programs read that array directly, so nothing is copied or looked up.
 */
#ifndef MPSIM_FORM_H
#define MPSIM_FORM_H

#include "model.h"

/* What an equation is, for messages and for `mpsim equations`. */
typedef enum feq_kind {
  FEQ_NODE,      /* continuity of node `index` */
  FEQ_ELEM,      /* constitutive equation of element `index` (pair 1) */
  FEQ_ELEM2,     /* ... of pair 2 of element `index` */
  FEQ_BLOCK,     /* equation of the block element `index` */
  FEQ_BT_STATE,  /* internal state equation `sub` of BT element `index` */
  FEQ_SYSVAR,    /* implicit equation `index` of the model */
  FEQ_DEF,       /* definition `index` */
} feq_kind;

typedef struct feq {
  uint8_t kind;
  int index, sub;
} feq;

typedef struct form_lin form_lin;

typedef struct mp_system {
  const mp_model *m;
  xpool *pool;            /* the model's pool (expressions are added to it) */
  int n;                  /* unknowns = equations */
  int nvars;              /* length of vals: model variables + internal ones */
  int *unk_var;           /* unknown k -> its variable */
  int *unk_dvar;          /* unknown k -> the variable of its derivative (-1 when it has none) */
  int *var_unk;           /* variable -> unknown, -1 when the variable is not an unknown */
  int *dvar_unk;          /* derivative variable -> the unknown it derives, else -1 */
  unsigned char *differential; /* the derivative of unknown k appears in F */
  char **unk_name;        /* for messages: "V.Ay" style names */
  xnode **res;            /* residual expression of equation i */
  feq *eqs;
  mp_loc *eq_loc;
  int src_var;            /* variable scaling every independent source (1; source stepping) */
  /* Jacobian pattern, compressed sparse columns */
  int nnz;
  int *colptr, *rowind;
  /* the compiled programs: prog's outputs are [F_0 .. F_{n-1}, partial_0 .. partial_{npart-1}],
   * prog_res's the residuals alone (most evaluations in a Newton iteration need no Jacobian) */
  xprog *prog;
  xprog *prog_res;
  int npart;
  int *part_pos;          /* index into the CSC values */
  unsigned char *part_deriv; /* the partial is with respect to a derivative (scaled by cj) */
  int *diag_pos;          /* CSC position of (i, i) for node rows (gmin), -1 otherwise */
  double *vals;           /* the value array, nvars long */
  double *out;            /* program outputs */
  double *jac;            /* CSC values */
  /* output evaluation of definitions that are not unknowns, in dependency order */
  int nouts_def;
  int *outdef_var;
  xprog **outdef_prog;
  int linear;             /* every residual is linear in x and x' with constant coefficients */
  /* delay(x, tau): the value x had at an earlier time, from the run's history (NULL: none kept,
   * delay reads the present value; see xeval) */
  double (*delay)(void *user, const xnode *x, double t_past);
  void *delay_user;
  form_lin *lin;          /* the residual as G x + C x' + f(t), when form_lin_prepare found it */
} mp_system;

/* Linear systems (form_lin.c). When every residual is affine in the unknowns and their
 * derivatives with constant coefficients, F = G x + C x' + f(t): form_lin_prepare() finds that
 * (once; it returns 1 and sets s->lin, else 0), form_lin_residual() evaluates F as a sparse
 * product (nonzero when a value is not finite), form_lin_jac() writes G + cj*C into s->jac.
 * Neither touches s->vals beyond reading the source scale. */
int form_lin_prepare(mp_system *s);
int form_lin_residual(mp_system *s, double t, const double *x, const double *xd, double *r);
void form_lin_jac(mp_system *s, double cj);
void form_lin_free(form_lin *L);

/* Builds the system; structural errors go to d and make it return NULL. */
mp_system *form_build(const mp_model *m, mp_diags *d);
void form_free(mp_system *s);
/* For a system assembled beside the formulation (slide.c) from res, unk_var, unk_dvar, var_unk,
 * dvar_unk, nvars and pool: the Jacobian pattern (colptr, rowind, diag_pos, nnz), the partials
 * (npart, part_pos, part_deriv), differential, linear, and the programs prog and prog_res. */
void form_compile_jacobian(mp_system *s);

/* Puts x and xd into vals (and the definitions evaluated for output). */
void form_set(mp_system *s, double t, const double *x, const double *xd);
/* Evaluates F(t, x, xd) into r; with jac != 0 also the Jacobian dF/dx + cj*dF/dxd into s->jac.
 * Returns 0, or nonzero when a value is not finite (the first bad equation in *bad_eq). */
int form_eval(mp_system *s, double t, const double *x, const double *xd, double cj, double *r, int jac, int *bad_eq);
/* Evaluates the output definitions for the current vals (after form_eval or form_set). */
void form_eval_outdefs(mp_system *s, double t);

/* The two halves of the Jacobian at (t, x, xd), on the CSC pattern of s: G = dF/dx, C = dF/dx'
 * (arrays of s->nnz values). With them a linearised system reads G*X + s*C*X = -B*U. */
void form_jac_split(mp_system *s, double t, const double *x, const double *xd, double *G, double *C);
/* B = dF/du for the value u of the independent source element `elem` (E or J): the column that a
 * unit excitation of the source adds to the equations (dense, s->n values). Returns 0, or -1
 * when elem is not an E or J element. */
int form_input_vector(const mp_system *s, int elem, double *B);

/* Sets the unknowns that stand for definitions to their bodies' values at (t, x): a start for
 * Newton's method that does not begin from a meaningless zero. */
void form_prime_defs(mp_system *s, double t, double *x);

/* Maximum matching of nr rows to nc columns over row lists (rowptr, cols): col_of[r], row_of[c]
 * get the partners, -1 when unmatched. With preset, the arrays come filled: rows with
 * col_of[r] != -1 are left alone and columns with row_of[c] == -2 are never used. Returns the
 * number of pairs this call made. */
int form_matching(int nr, int nc, const int *rowptr, const int *cols, int *col_of, int *row_of, int preset);

/* Names for messages: "node Ay", "element 'DRIVER' (E)", ... */
void form_eq_name(const mp_system *s, int eq, strbuf *sb);

/* `mpsim equations`: the system as the course's tables. */
void form_print(const mp_system *s, FILE *f);

#endif
