/* expr.h — the expression engine.
 *
 * Expressions are immutable nodes in a hash-consed pool: building the same expression twice
 * returns the same node, so common subexpressions are shared and structural equality is pointer
 * equality. Every constructor folds constants and simplifies (no 0*x, 1*x, x+0, x-0, x/1, x^1,
 * --x left behind). On top of that:
 *
 *   x_diff      exact symbolic partial derivative with respect to one variable
 *   x_diff_time explicit partial derivative with respect to `time`
 *   x_ddt       total time derivative (the `%` operator of language.md 5.4)
 *   xprog       compilation of a set of expressions (e.g. a value and its partial derivatives)
 *               into one flat register program with shared subexpressions, evaluated without
 *               walking a tree or allocating.
 *
 * Variables are plain integers; what they mean (a node's across variable, a derivative, a
 * definition) is the caller's business, told to x_ddt through an xenv.
 */
#ifndef MPSIM_EXPR_H
#define MPSIM_EXPR_H

#include <stdint.h>
#include <stdio.h>

#include "util.h"

typedef enum xkind {
  X_NUM,   /* constant: num */
  X_VAR,   /* variable: var */
  X_TIME,  /* the independent variable */
  X_NEG,   /* -a */
  X_NOT,   /* !a : 1 when a == 0, else 0 */
  X_ADD, X_SUB, X_MUL, X_DIV, X_POW,
  X_LT, X_LE, X_GT, X_GE, X_EQ, X_NE, /* comparisons: 1 or 0 */
  X_AND, X_OR,                        /* logical: 1 or 0, nonzero counts as true */
  X_FN,    /* built-in function fn with nargs args */
  X_UFN,   /* user function ufn (table/lin/pol), derivative order `order`, one arg */
  X__COUNT
} xkind;

typedef enum xfn {
  FN_SIN, FN_COS, FN_TAN, FN_ASIN, FN_ACOS, FN_ATAN, FN_ATAN2,
  FN_SINH, FN_COSH, FN_TANH, FN_EXP, FN_LN, FN_LOG10, FN_SQRT,
  FN_ABS, FN_SGN, FN_MIN, FN_MAX, FN_FLOOR, FN_CEIL, FN_MOD, FN_HYPOT,
  FN_IF,      /* if(c, a, b) */
  FN_STP,     /* stp(x): 0 for x < 0, 1 for x >= 0 */
  FN_PULSE,   /* pulse(t, td, tr, tw, tf, T) */
  FN_DPULSE,  /* internal: d pulse / d t, same arguments */
  FN_DELAY,   /* delay(x, tau) — needs the run's history, see xeval */
  FN_RND,     /* rnd(dt, seed): uniform [0,1) held for dt — a function of time */
  FN_GAUSS,   /* gauss(dt, seed): standard normal held for dt — a function of time */
  FN__COUNT
} xfn;

/* Name, minimum and maximum argument count (-1: any) of a built-in function, for the parser. */
typedef struct xfn_info {
  const char *name;
  int min_args, max_args;
} xfn_info;
extern const xfn_info xfn_table[FN__COUNT];
/* Looks up a user-visible built-in by name (case-insensitive; `log` is `ln`). -1 if none.
 * FN_DPULSE is internal and not found by name. */
int xfn_lookup(const char *name);

typedef struct xnode xnode;
struct xnode {
  uint8_t kind;      /* xkind */
  uint8_t fn;        /* xfn for X_FN */
  uint16_t nargs;
  uint32_t id;       /* creation index in the pool: unique, usable as a dense key */
  uint32_t hash;
  /* Bit (var mod 32) of every variable the node reads: a node without bit b reads no variable
   * v with v mod 32 == b, so walks that look for one variable skip it. Fits in the padding. */
  uint32_t vmask;
  union {
    double num;      /* X_NUM */
    int var;         /* X_VAR */
    struct {
      int ufn;       /* X_UFN: index into the pool's user functions */
      int order;     /* 0 value, 1 first derivative, ... */
    } u;
  };
  xnode *args[];     /* nargs children */
};

/* User-defined functions of language.md 3.3. */
typedef enum { UFN_TAB, UFN_LIN, UFN_POL } ufn_kind;
typedef struct xufn {
  const char *name;  /* as written, for printing; copied by the pool */
  ufn_kind kind;
  int n;             /* TAB: number of points; POL: number of coefficients */
  double *x, *y;     /* TAB: abscissas (non-decreasing) and ordinates; owned by the pool */
  double *c;         /* POL: c[0] + c[1] x + ...; owned by the pool */
  double a, b, l, u, sl, su;  /* LIN */
} xufn;

typedef struct xpool xpool;

xpool *xpool_new(void);
void xpool_free(xpool *p);
int xpool_count(const xpool *p);   /* nodes created so far (all ids are below this) */

/* Registers a user function (arrays are copied). Returns its index. */
int xpool_add_ufn(xpool *p, const xufn *f);
const xufn *xpool_ufn(const xpool *p, int index);
/* Value of user function f's derivative of the given order at x (order 0: the value). At a TAB
 * or LIN corner the derivative is the one on the right. */
double xufn_eval(const xufn *f, int order, double x);

/* ---- constructors (all fold and simplify) --------------------------------------------- */
xnode *x_num(xpool *p, double v);
xnode *x_var(xpool *p, int var);
xnode *x_time(xpool *p);
xnode *x_un(xpool *p, xkind k, xnode *a);             /* X_NEG, X_NOT */
xnode *x_bin(xpool *p, xkind k, xnode *a, xnode *b);  /* X_ADD ... X_OR */
xnode *x_fn(xpool *p, xfn fn, int nargs, xnode **args);
xnode *x_ufn(xpool *p, int ufn, int order, xnode *arg);
/* shorthands */
xnode *x_add(xpool *p, xnode *a, xnode *b);
xnode *x_sub(xpool *p, xnode *a, xnode *b);
xnode *x_mul(xpool *p, xnode *a, xnode *b);
xnode *x_div(xpool *p, xnode *a, xnode *b);
xnode *x_neg(xpool *p, xnode *a);

int x_is_num(const xnode *e, double v);   /* e is the constant v */
/* True when e reads no variable, no time and no delay/rnd/gauss: it is a constant expression
 * (after folding such an expression is always an X_NUM, except for values like 0/0). */
int x_is_const(const xnode *e);
int x_reads_time(const xnode *e);          /* explicitly, or through rnd/gauss */
/* Calls fn for every distinct variable e reads (each once). */
void x_foreach_var(xpool *p, xnode *e, void (*fn)(void *user, int var), void *user);

/* ---- derivatives ------------------------------------------------------------------------ */

/* Partial derivative with respect to variable var, all other variables and time held fixed.
 * delay(x, tau) has zero partial derivatives (it reads the past), rnd/gauss too. */
xnode *x_diff(xpool *p, xnode *e, int var);
/* Explicit partial derivative with respect to time (variables held fixed). */
xnode *x_diff_time(xpool *p, xnode *e);

/* How x_ddt sees the variables. */
typedef struct xenv {
  void *user;
  /* The variable that holds d(var)/dt, or -1 when there is none. */
  int (*dvar)(void *user, int var);
  /* For a variable that stands for a definition: its body, whose time derivative is used
   * instead of dvar. NULL for every other variable. */
  xnode *(*defbody)(void *user, int var);
} xenv;

/* Total time derivative: d/dt of explicit time dependence plus, for every variable read,
 * the partial derivative times the variable's derivative. Returns NULL when a variable has
 * no derivative; then *bad_var is set to it (the caller names it in an error). */
xnode *x_ddt(xpool *p, xnode *e, const xenv *env, int *bad_var);

/* Replaces every variable v for which map(user, v) returns an expression by that expression
 * (NULL keeps v), simplifying as it rebuilds. */
xnode *x_subst(xpool *p, xnode *e, xnode *(*map)(void *user, int var), void *user);

/* ---- evaluation --------------------------------------------------------------------------- */

/* What an evaluation needs beyond the expression itself. */
typedef struct xeval {
  const double *vars;   /* value of every variable, indexed by variable number */
  double time;
  /* delay(x, tau): the value x had at time t_past (the caller keeps the history). When NULL,
   * delay returns the current value of x (valid only while time - tau precedes the run). */
  double (*delay)(void *user, const xnode *x, double t_past);
  void *user;
} xeval;

/* Evaluates by walking the tree: slow, for tests and one-off values. */
double x_eval(xpool *p, xnode *e, const xeval *ev);
/* rnd and gauss as pure functions of (dt, seed, time). */
double x_rnd(double dt, double seed, double t);
double x_gauss(double dt, double seed, double t);
double x_pulse(double t, double td, double tr, double tw, double tf, double per);
double x_dpulse(double t, double td, double tr, double tw, double tf, double per);

/* ---- compiled programs ---------------------------------------------------------------------- */

typedef struct xprog xprog;

/* Compiles outs[0..nout) into one program; shared subexpressions are computed once.
 * The program keeps what it needs; the pool may be freed afterwards... except for delay,
 * whose x argument is handed back to the xeval callback (keep the pool while evaluating). */
xprog *xprog_compile(xpool *p, int nout, xnode *const *outs);
/* The same for outs[0..nout), and in *first the program of outs[0..nfirst) alone, from one
 * compilation: that program is the start of the whole one (same instructions, same registers),
 * so both compute the first outputs alike to the bit. */
xprog *xprog_compile_split(xpool *p, int nout, xnode *const *outs, int nfirst, xprog **first);
void xprog_free(xprog *g);
/* Writes the nout values to out. Allocates nothing. */
void xprog_eval(xprog *g, const xeval *ev, double *out);
int xprog_size(const xprog *g);   /* number of instructions, for statistics */

/* ---- printing ------------------------------------------------------------------------------- */

/* Writes e in the language's syntax with minimal parentheses. name(user, var, sb) writes a
 * variable's name; NULL writes `x<var>`. */
typedef void (*xname_fn)(void *user, int var, strbuf *sb);
void x_print(xpool *p, const xnode *e, strbuf *sb, xname_fn name, void *user);

#endif
