/* model.h — the flat model that elaboration hands to formulation and the analyses.
 *
 * Everything is resolved: submodels are expanded (internal names carry the instance path,
 * `car.spring`), parameters are folded into numbers, every expression is a node of the model's
 * expression pool whose variables are entries of `vars`. Node 0 is the reference node.
 */
#ifndef MPSIM_MODEL_H
#define MPSIM_MODEL_H

#include "ast.h"
#include "expr.h"

/* What an expression variable stands for. */
typedef enum mv_kind {
  MV_NODE_V,    /* across variable of node `index` */
  MV_NODE_VD,   /* its time derivative */
  MV_ELEM_I,    /* through variable of element `index` (pair 1) */
  MV_ELEM_ID,
  MV_ELEM_I2,   /* through variable of pair 2 of a four-pole element */
  MV_ELEM_ID2,
  MV_SIGNAL,    /* signal `index` (block output) */
  MV_SIGNAL_D,
  MV_SYSVAR,    /* SYSVAR unknown `index` */
  MV_SYSVAR_D,
  MV_DEF,       /* variable definition `index` (its body: defs[index].x) */
} mv_kind;

typedef struct m_var {
  uint8_t kind;      /* mv_kind */
  uint8_t used;      /* read by some expression of the model or of an analysis */
  int index;
  int deriv;         /* variable holding d/dt of this one, -1 when none */
} m_var;

typedef struct m_node {
  const char *name;  /* "0" for the reference */
  mp_loc loc;        /* first occurrence */
  int v, vd;         /* variables */
} m_node;

typedef struct m_elem {
  const char *name;
  mp_loc loc;
  uint8_t type;      /* el_type */
  int n[4];          /* nodes: pair 1 = n[0]-n[1], pair 2 = n[2]-n[3] (four-poles) */
  xnode *value;      /* value / condition / BT input; NULL for N */
  int nnum, nden;    /* BT coefficients, rising powers of s */
  double *num, *den;
  int l1, l2;        /* M: the coupled L elements */
  int out;           /* blocks: output signal */
  int i, id, i2, id2;/* through variables (-1 for blocks and M) */
  ast_doc doc;
} m_elem;

typedef struct m_signal {
  const char *name;
  mp_loc loc;
  int var, dvar;
  int elem;          /* the block that produces it */
  ast_doc doc;
} m_signal;

typedef struct m_sysvar {
  const char *name;
  mp_loc loc;
  int var, dvar;
} m_sysvar;

typedef struct m_def {   /* a definition that is not constant */
  const char *name;
  mp_loc loc;
  xnode *x;
  int var;
  ast_doc doc;
} m_def;

typedef struct m_param {
  const char *name;  /* hierarchical for instance parameters (BI.c) */
  mp_loc loc;
  double value;
  int top;           /* a top-level parameter: overridable with -D, SWEEP, DC sweeps */
  int overridden;
  ast_doc doc;
} m_param;

typedef struct m_eq {   /* residual = lhs - rhs */
  xnode *x;
  mp_loc loc;
} m_eq;

typedef struct m_item {  /* a PRINT / OUTPUT / FOURIER item */
  const char *text;
  const char *unit;      /* NULL when unknown */
  xnode *x;
  mp_loc loc;
} m_item;

typedef enum { IC_CAP_V, IC_IND_I, IC_VAR } ic_kind;
typedef struct m_ic {
  uint8_t kind;          /* IC_CAP_V: V of C element `index`; IC_IND_I: I of L element `index`;
                            IC_VAR: variable `index` (BI output signal, SYSVAR) */
  int index;
  double value;
  mp_loc loc;
} m_ic;

enum { OPT_RTOL, OPT_ATOL, OPT_HMAX, OPT_HMIN, OPT_H0, OPT_MAXORD, OPT_MAXSTEPS, OPT__COUNT };
extern const char *const opt_names[OPT__COUNT];

typedef struct m_section {
  uint8_t kind;          /* sec_kind */
  int index;             /* 1-based among analysis sections */
  mp_loc loc;
  /* *TR */
  int dc;                /* DC; present */
  int dc_sweep;          /* DC p = a, b [, n] */
  int dc_param;          /* index into params */
  double dc_from, dc_to;
  int dc_n;
  int tr;                /* TR t0 tf present */
  double t0, tf;
  VEC(m_ic) ic;
  int print_n;           /* PRINT (n); 0 when absent */
  int has_print;
  VEC(m_item) print;
  int sweep_param;       /* -1 when no SWEEP */
  VEC(double) sweep_values;
  double fourier_T;
  int fourier_n;         /* 0 when no FOURIER */
  VEC(m_item) fourier;
  double opt[OPT__COUNT];
  int opt_set[OPT__COUNT];
  /* *AC *PZ *TRA *FRE */
  int input;             /* element index, -1 when none */
  VEC(m_item) outputs;
  int lin;               /* AC LIN / FRE LIN */
  double f1, f2;         /* AC, FRE */
  int npoints;           /* AC, FRE, TRA n; 0 = default */
  int has_range;         /* the AC / TRA / FRE statement itself is present */
  int impulse;           /* TRA IMPULSE */
} m_section;

typedef struct mp_model {
  arena arena;
  xpool *pool;
  const char *title;
  const char *file;            /* the problem file's path */
  VEC(m_var) vars;
  VEC(m_node) nodes;           /* nodes.v[0] is the reference */
  VEC(m_elem) elems;
  VEC(m_signal) signals;
  VEC(m_sysvar) sysvars;
  VEC(m_def) defs;
  VEC(m_param) params;
  VEC(m_eq) eqs;
  VEC(m_section) sections;
  int ninstances;
  int nufns;
} mp_model;

/* Elaboration options. */
typedef struct elab_opts {
  int ndefines;
  const char **define_names;   /* -D name=value (value parsed as an expression) */
  const char **define_values;
  int nlibdirs;
  const char **libdirs;        /* -L */
  const char *mpsim_path;      /* $MPSIM_PATH (NULL: none) */
} elab_opts;

/* Elaborates a parsed problem file. Returns NULL after errors (in d). */
mp_model *elab_model(const ast_file *f, const elab_opts *o, mp_diags *d);
void model_free(mp_model *m);

/* A variable's printable name: "V.x", "I.e", "VD.x", the signal / SYSVAR / definition name. */
void model_var_name(const mp_model *m, int var, strbuf *sb);
/* xname_fn adaptor for x_print */
void model_xname(void *model, int var, strbuf *sb);

/* The standard library compiled into mpsim (language.md 4.3): submodel definitions source. */
extern const char mpsim_stdlib_text[];

#endif
