/* expr.c — the expression engine (see expr.h): a hash-consed node pool whose constructors fold
 * and simplify, exact symbolic derivatives, tree evaluation, compilation into flat register
 * programs, and printing in the language's syntax.
 *
 * One rule keeps the three ways of computing a value (constant folding, x_eval, xprog_eval) in
 * agreement to the bit: every operation is computed by the same function, op_value(), or by the
 * same single IEEE operation. (Build without -ffp-contract=fast, which -std=c11 implies.)
 */
#include "expr.h"

#include <assert.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define PI 3.14159265358979323846

/* ---- built-in function table --------------------------------------------------------------- */

const xfn_info xfn_table[FN__COUNT] = {
    [FN_SIN] = {"sin", 1, 1},     [FN_COS] = {"cos", 1, 1},       [FN_TAN] = {"tan", 1, 1},
    [FN_ASIN] = {"asin", 1, 1},   [FN_ACOS] = {"acos", 1, 1},     [FN_ATAN] = {"atan", 1, 1},
    [FN_ATAN2] = {"atan2", 2, 2}, [FN_SINH] = {"sinh", 1, 1},     [FN_COSH] = {"cosh", 1, 1},
    [FN_TANH] = {"tanh", 1, 1},   [FN_EXP] = {"exp", 1, 1},       [FN_LN] = {"ln", 1, 1},
    [FN_LOG10] = {"log10", 1, 1}, [FN_SQRT] = {"sqrt", 1, 1},     [FN_ABS] = {"abs", 1, 1},
    [FN_SGN] = {"sgn", 1, 1},     [FN_MIN] = {"min", 1, -1},      [FN_MAX] = {"max", 1, -1},
    [FN_FLOOR] = {"floor", 1, 1}, [FN_CEIL] = {"ceil", 1, 1},     [FN_MOD] = {"mod", 2, 2},
    [FN_HYPOT] = {"hypot", 2, 2}, [FN_IF] = {"if", 3, 3},         [FN_STP] = {"stp", 1, 1},
    [FN_PULSE] = {"pulse", 6, 6}, [FN_DPULSE] = {"dpulse", 6, 6}, [FN_DELAY] = {"delay", 2, 2},
    [FN_RND] = {"rnd", 2, 2},     [FN_GAUSS] = {"gauss", 2, 2},
};

int xfn_lookup(const char *name) {
  if (str_ieq(name, "log")) return FN_LN;
  for (int i = 0; i < FN__COUNT; i++)
    if (i != FN_DPULSE && str_ieq(name, xfn_table[i].name)) return i;
  return -1;
}

/* ---- numeric kernels ------------------------------------------------------------------------ */

static uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

static uint64_t dbl_bits(double v) {
  uint64_t u;
  memcpy(&u, &v, sizeof u);
  return u;
}

/* A uniform double in [0,1) from (seed, the dt-slot that contains t, stream). dt <= 0 holds
 * nothing: every distinct t gets its own value. */
static double hashed_uniform(double dt, double seed, double t, uint64_t stream) {
  double k = dt > 0 ? floor(t / dt) : t;
  if (seed == 0) seed = 0; /* -0 and +0 are the same seed */
  uint64_t slot = fabs(k) < 9.0e18 ? (uint64_t)(int64_t)k : dbl_bits(k);
  uint64_t h = splitmix64(splitmix64(dbl_bits(seed)) ^ slot);
  h = splitmix64(h + stream);
  return (double)(h >> 11) * 0x1.0p-53;
}

double x_rnd(double dt, double seed, double t) { return hashed_uniform(dt, seed, t, 0); }

/* Box–Muller; 1 - u1 lies in (0, 1], so the logarithm is finite. */
double x_gauss(double dt, double seed, double t) {
  double u1 = hashed_uniform(dt, seed, t, 1), u2 = hashed_uniform(dt, seed, t, 2);
  return sqrt(-2.0 * log(1.0 - u1)) * cos(2.0 * PI * u2);
}

/* Position inside the current period, or -1 before the first pulse. */
static double pulse_phase(double t, double td, double per) {
  double s = t - td;
  if (!(s >= 0)) return -1;
  if (per > 0) s = fmod(s, per);
  return s;
}

/* Each edge is tested with `<`, so at a corner the value on the right holds, and a zero-length
 * edge is a jump. */
double x_pulse(double t, double td, double tr, double tw, double tf, double per) {
  double s = pulse_phase(t, td, per);
  if (s < 0) return 0;
  if (s < tr) return s / tr;
  s -= tr > 0 ? tr : 0;
  if (s < tw) return 1;
  s -= tw > 0 ? tw : 0;
  if (s < tf) return 1 - s / tf;
  return 0;
}

double x_dpulse(double t, double td, double tr, double tw, double tf, double per) {
  double s = pulse_phase(t, td, per);
  if (s < 0) return 0;
  if (s < tr) return 1 / tr;
  s -= tr > 0 ? tr : 0;
  if (s < tw) return 0;
  s -= tw > 0 ? tw : 0;
  if (s < tf) return -1 / tf;
  return 0;
}

/* Floored modulo with the sign of y, as Python's %. mod(x, 0) is x: the choice that keeps
 * mod(time, T) harmless when a parameter sweep sets T to 0, and avoids a NaN. */
static double fmod_floor(double x, double y) {
  if (y == 0) return x;
  double r = fmod(x, y);
  if (r != 0) {
    if ((r < 0) != (y < 0)) r += y;
  } else {
    r = copysign(0.0, y);
  }
  return r;
}

static double truth(int c) { return c ? 1.0 : 0.0; }

static double fn_value(int fn, int n, const double *v, double time) {
  switch (fn) {
    case FN_SIN:
      return sin(v[0]);
    case FN_COS:
      return cos(v[0]);
    case FN_TAN:
      return tan(v[0]);
    case FN_ASIN:
      return asin(v[0]);
    case FN_ACOS:
      return acos(v[0]);
    case FN_ATAN:
      return atan(v[0]);
    case FN_ATAN2:
      return atan2(v[0], v[1]);
    case FN_SINH:
      return sinh(v[0]);
    case FN_COSH:
      return cosh(v[0]);
    case FN_TANH:
      return tanh(v[0]);
    case FN_EXP:
      return exp(v[0]);
    case FN_LN:
      return log(v[0]);
    case FN_LOG10:
      return log10(v[0]);
    case FN_SQRT:
      return sqrt(v[0]);
    case FN_ABS:
      return fabs(v[0]);
    case FN_SGN:
      return v[0] > 0 ? 1.0 : v[0] < 0 ? -1.0 : 0.0;
    case FN_MIN: {
      double r = v[0];
      for (int i = 1; i < n; i++)
        if (v[i] < r) r = v[i];
      return r;
    }
    case FN_MAX: {
      double r = v[0];
      for (int i = 1; i < n; i++)
        if (v[i] > r) r = v[i];
      return r;
    }
    case FN_FLOOR:
      return floor(v[0]);
    case FN_CEIL:
      return ceil(v[0]);
    case FN_MOD:
      return fmod_floor(v[0], v[1]);
    case FN_HYPOT:
      return hypot(v[0], v[1]);
    case FN_IF:
      return v[0] != 0 ? v[1] : v[2];
    case FN_STP:
      return truth(v[0] >= 0);
    case FN_PULSE:
      return x_pulse(v[0], v[1], v[2], v[3], v[4], v[5]);
    case FN_DPULSE:
      return x_dpulse(v[0], v[1], v[2], v[3], v[4], v[5]);
    case FN_DELAY:
      return v[0]; /* no history: the current value (callers handle delay first) */
    case FN_RND:
      return x_rnd(v[0], v[1], time);
    case FN_GAUSS:
      return x_gauss(v[0], v[1], time);
  }
  return NAN;
}

/* The value of operation (kind, fn) on argument values v[0..n). Not for leaves or X_UFN. */
static double op_value(int kind, int fn, int n, const double *v, double time) {
  switch (kind) {
    case X_NEG:
      return -v[0];
    case X_NOT:
      return truth(v[0] == 0);
    case X_ADD:
      return v[0] + v[1];
    case X_SUB:
      return v[0] - v[1];
    case X_MUL:
      return v[0] * v[1];
    case X_DIV:
      return v[0] / v[1];
    case X_POW:
      return pow(v[0], v[1]);
    case X_LT:
      return truth(v[0] < v[1]);
    case X_LE:
      return truth(v[0] <= v[1]);
    case X_GT:
      return truth(v[0] > v[1]);
    case X_GE:
      return truth(v[0] >= v[1]);
    case X_EQ:
      return truth(v[0] == v[1]);
    case X_NE:
      return truth(v[0] != v[1]);
    case X_AND:
      return truth(v[0] != 0 && v[1] != 0);
    case X_OR:
      return truth(v[0] != 0 || v[1] != 0);
    case X_FN:
      return fn_value(fn, n, v, time);
  }
  return NAN;
}

/* ---- user functions --------------------------------------------------------------------------- */

/* Index i of the segment [x[i], x[i+1]) that holds xv, for x[0] <= xv < x[n-1]. The largest
 * such i is taken, so at a repeated abscissa the later point wins. */
static int tab_segment(const xufn *f, double xv) {
  int lo = 0, hi = f->n - 1;
  while (hi - lo > 1) {
    int mid = lo + (hi - lo) / 2;
    if (f->x[mid] <= xv)
      lo = mid;
    else
      hi = mid;
  }
  return lo;
}

static double tab_eval(const xufn *f, int order, double xv) {
  int n = f->n;
  if (n <= 0) return 0;
  if (order >= 2 || (order == 1 && n == 1)) return 0;
  if (n == 1 || xv < f->x[0]) return order ? 0 : f->y[0];
  if (xv >= f->x[n - 1]) return order ? 0 : f->y[n - 1];
  int i = tab_segment(f, xv);
  double dx = f->x[i + 1] - f->x[i], dy = f->y[i + 1] - f->y[i];
  if (order == 1) return dy / dx;
  return f->y[i] + dy * ((xv - f->x[i]) / dx);
}

static double lin_eval(const xufn *f, int order, double xv) {
  if (order >= 2) return 0;
  if (order == 1) return xv < f->l ? f->sl : xv >= f->u ? f->su : f->b;
  if (xv < f->l) return (f->a + f->b * f->l) + f->sl * (xv - f->l);
  if (xv > f->u) return (f->a + f->b * f->u) + f->su * (xv - f->u);
  return f->a + f->b * xv;
}

/* k-th derivative of c[0] + c[1] x + ...: Horner over c[i] * i!/(i-k)!. */
static double pol_eval(const xufn *f, int order, double xv) {
  double r = 0;
  for (int i = f->n - 1; i >= order; i--) {
    double ff = 1;
    for (int j = 0; j < order; j++) ff *= (double)(i - j);
    r = r * xv + f->c[i] * ff;
  }
  return r;
}

double xufn_eval(const xufn *f, int order, double x) {
  switch (f->kind) {
    case UFN_TAB:
      return tab_eval(f, order, x);
    case UFN_LIN:
      return lin_eval(f, order, x);
    case UFN_POL:
      return pol_eval(f, order, x);
  }
  return NAN;
}

/* Copies f into a (name and arrays included). */
static void ufn_copy(arena *a, xufn *dst, const xufn *f) {
  *dst = *f;
  dst->name = arena_strdup(a, f->name ? f->name : "?");
  dst->x = dst->y = dst->c = NULL;
  size_t bytes = (size_t)(f->n > 0 ? f->n : 0) * sizeof(double);
  if (f->kind == UFN_TAB && bytes) {
    dst->x = arena_alloc(a, bytes);
    dst->y = arena_alloc(a, bytes);
    memcpy(dst->x, f->x, bytes);
    memcpy(dst->y, f->y, bytes);
  } else if (f->kind == UFN_POL && bytes) {
    dst->c = arena_alloc(a, bytes);
    memcpy(dst->c, f->c, bytes);
  }
  if (f->kind != UFN_TAB && f->kind != UFN_POL) dst->n = 0;
}

/* ---- the pool ---------------------------------------------------------------------------------- */

/* Every walk over the DAG keeps, for the call's duration, what it learnt about each node it
 * visited. The pool lends it one of these tables indexed by node id: an entry counts only when
 * its stamp is the table's current epoch, so starting a walk costs one increment (no clearing)
 * and its cost follows the nodes visited, not the size of the pool. A walk started while every
 * table is lent out (a callback that walks again) falls back to a private hash map. */
typedef union idval {
  xnode *node;
  double num;
  int32_t reg;
} idval;

typedef VEC(const xnode *) nodestack;

typedef struct walktab {
  uint32_t *stamp; /* stamp[id] == epoch: val[id] is set */
  idval *val;
  uint32_t cap;    /* ids below cap have a slot */
  uint32_t epoch;
  int busy;
  nodestack stack; /* for iterative walks */
} walktab;

enum { NWALKTAB = 3, NUMCACHE_BITS = 6 };

struct xpool {
  arena mem;     /* nodes and user functions */
  xnode **slots; /* open-addressing hash table of every node; cap is a power of two */
  uint32_t cap;
  int count;
  VEC(xufn *) ufns;
  walktab walk[NWALKTAB];
  /* x_diff of node id with respect to a variable it does not read (the same node whatever the
   * variable), NULL when not computed yet; zd_cap slots */
  xnode **zd;
  uint32_t zd_cap;
  xnode *num0, *num1; /* the constants 0 and 1 (not -0), once made */
  xnode *numcache[1 << NUMCACHE_BITS]; /* see x_num */
};

xpool *xpool_new(void) {
  xpool *p = xcalloc(1, sizeof *p);
  arena_init(&p->mem);
  p->cap = 1024;
  p->slots = xcalloc(p->cap, sizeof *p->slots);
  return p;
}

void xpool_free(xpool *p) {
  if (!p) return;
  arena_free(&p->mem);
  free(p->slots);
  vec_free(p->ufns);
  for (int i = 0; i < NWALKTAB; i++) {
    free(p->walk[i].stamp);
    free(p->walk[i].val);
    vec_free(p->walk[i].stack);
  }
  free(p->zd);
  free(p);
}

int xpool_count(const xpool *p) { return p->count; }

int xpool_add_ufn(xpool *p, const xufn *f) {
  xufn *u = arena_alloc(&p->mem, sizeof *u);
  ufn_copy(&p->mem, u, f);
  vec_push(p->ufns, u);
  return p->ufns.n - 1;
}

const xufn *xpool_ufn(const xpool *p, int index) {
  return index >= 0 && index < p->ufns.n ? p->ufns.v[index] : NULL;
}

/* The union's bits, so that one comparison covers num, var and (ufn, order). */
static uint64_t payload(xkind kind, double num, int var, int ufn, int order) {
  switch (kind) {
    case X_NUM:
      return dbl_bits(num);
    case X_VAR:
      return (uint32_t)var;
    case X_UFN:
      return (uint32_t)ufn | (uint64_t)(uint32_t)order << 32;
    default:
      return 0;
  }
}

static uint64_t node_payload(const xnode *e) {
  switch (e->kind) {
    case X_NUM:
      return payload(X_NUM, e->num, 0, 0, 0);
    case X_VAR:
      return payload(X_VAR, 0, e->var, 0, 0);
    case X_UFN:
      return payload(X_UFN, 0, 0, e->u.ufn, e->u.order);
    default:
      return 0;
  }
}

/* Children are hashed by id, not address, so that the table layout is reproducible. */
static uint32_t node_hash(xkind kind, int fn, int nargs, uint64_t pl, xnode *const *args) {
  uint64_t h = splitmix64((uint64_t)kind << 24 | (uint64_t)fn << 16 | (uint64_t)nargs);
  h = splitmix64(h ^ pl);
  for (int i = 0; i < nargs; i++) h = splitmix64(h ^ args[i]->id);
  return (uint32_t)h ^ (uint32_t)(h >> 32);
}

static void pool_grow(xpool *p) {
  uint32_t cap = p->cap * 2;
  xnode **slots = xcalloc(cap, sizeof *slots);
  for (uint32_t i = 0; i < p->cap; i++) {
    xnode *e = p->slots[i];
    if (!e) continue;
    uint32_t j = e->hash & (cap - 1);
    while (slots[j]) j = (j + 1) & (cap - 1);
    slots[j] = e;
  }
  free(p->slots);
  p->slots = slots;
  p->cap = cap;
}

/* The one place nodes are made: returns the existing node equal to the description, or a new
 * one. No folding here; the constructors below do that. */
static xnode *intern(xpool *p, xkind kind, int fn, int nargs, xnode *const *args, double num, int var,
                     int ufn, int order) {
  uint64_t pl = payload(kind, num, var, ufn, order);
  uint32_t h = node_hash(kind, fn, nargs, pl, args);
  uint32_t mask = p->cap - 1, i = h & mask;
  for (xnode *e; (e = p->slots[i]) != NULL; i = (i + 1) & mask) {
    if (e->hash != h || e->kind != kind || e->fn != fn || e->nargs != nargs) continue;
    if (node_payload(e) != pl) continue;
    int same = 1;
    for (int k = 0; k < nargs && same; k++) same = e->args[k] == args[k];
    if (same) return e;
  }
  xnode *e = arena_alloc(&p->mem, offsetof(xnode, args) + (size_t)nargs * sizeof(xnode *));
  e->kind = (uint8_t)kind;
  e->fn = (uint8_t)fn;
  e->nargs = (uint16_t)nargs;
  e->id = (uint32_t)p->count++;
  e->hash = h;
  e->vmask = kind == X_VAR ? 1u << ((unsigned)var & 31u) : 0;
  for (int k = 0; k < nargs; k++) e->vmask |= args[k]->vmask;
  switch (kind) {
    case X_NUM:
      e->num = num;
      break;
    case X_VAR:
      e->var = var;
      break;
    case X_UFN:
      e->u.ufn = ufn;
      e->u.order = order;
      break;
    default:
      break;
  }
  for (int k = 0; k < nargs; k++) e->args[k] = args[k];
  p->slots[i] = e;
  if ((uint32_t)p->count * 2 > p->cap) pool_grow(p);
  return e;
}

static xnode *mk(xpool *p, xkind kind, int fn, int nargs, xnode *const *args) {
  return intern(p, kind, fn, nargs, args, 0, 0, 0, 0);
}

/* ---- constructors -------------------------------------------------------------------------- */

/* Folding makes the same few constants (0, -0, 1, the model's values) over and over: a small
 * direct-mapped cache of constant nodes, by bit pattern, spares most of them the hash table. */
xnode *x_num(xpool *p, double v) {
  uint64_t bits = dbl_bits(v);
  xnode **slot = &p->numcache[(bits * 0x9E3779B97F4A7C15ull) >> (64 - NUMCACHE_BITS)];
  if (*slot && dbl_bits((*slot)->num) == bits) return *slot;
  xnode *e = intern(p, X_NUM, 0, 0, NULL, v, 0, 0, 0);
  *slot = e;
  if (bits == 0) p->num0 = e;
  else if (bits == 0x3FF0000000000000ull) p->num1 = e;
  return e;
}
xnode *x_var(xpool *p, int var) { return intern(p, X_VAR, 0, 0, NULL, 0, var, 0, 0); }
xnode *x_time(xpool *p) { return mk(p, X_TIME, 0, 0, NULL); }

int x_is_num(const xnode *e, double v) { return e->kind == X_NUM && e->num == v; }
static int is_num(const xnode *e) { return e->kind == X_NUM; }
static int is_neg_num(const xnode *e) { return e->kind == X_NUM && e->num < 0; }

static xnode *fold(xpool *p, xkind kind, int fn, int nargs, xnode *const *args) {
  double v[8] = {0};
  assert(nargs <= 8 || kind == X_FN);
  double *vals = nargs <= 8 ? v : xmalloc((size_t)nargs * sizeof *vals);
  for (int i = 0; i < nargs; i++) vals[i] = args[i]->num;
  double r = op_value(kind, fn, nargs, vals, 0);
  if (vals != v) free(vals);
  return x_num(p, r);
}

/* e = c * rest with a constant c: gives c and rest. */
static int const_factor(const xnode *e, double *c, xnode **rest) {
  if (e->kind != X_MUL) return 0;
  for (int i = 0; i < 2; i++) {
    if (is_num(e->args[i])) {
      *c = e->args[i]->num;
      *rest = e->args[1 - i];
      return 1;
    }
  }
  return 0;
}

static xnode *make_neg(xpool *p, xnode *a) {
  double c;
  xnode *rest;
  if (is_num(a)) return x_num(p, -a->num);
  if (a->kind == X_NEG) return a->args[0];
  if (const_factor(a, &c, &rest)) return x_mul(p, x_num(p, -c), rest); /* exact */
  return mk(p, X_NEG, 0, 1, &a);
}

xnode *x_un(xpool *p, xkind k, xnode *a) {
  assert(k == X_NEG || k == X_NOT);
  if (k == X_NEG) return make_neg(p, a);
  if (is_num(a)) return fold(p, k, 0, 1, &a);
  return mk(p, k, 0, 1, &a);
}

/* Multiplication is commutative to the bit, so a constant factor is always put first; that
 * lets c1*(c2*x) be found from either side. */
static xnode *make_mul(xpool *p, xnode *a, xnode *b) {
  double c;
  xnode *rest;
  if (is_num(b) && !is_num(a)) {
    xnode *t = a;
    a = b;
    b = t;
  }
  if (x_is_num(a, 0)) return x_num(p, 0);
  if (is_num(a)) {
    if (a->num == 1) return b;
    if (a->num == -1) return make_neg(p, b);
    if (const_factor(b, &c, &rest)) return make_mul(p, x_num(p, a->num * c), rest);
    if (b->kind == X_NEG) return make_mul(p, x_num(p, -a->num), b->args[0]);
  } else if (a->kind == X_NEG && b->kind == X_NEG) {
    return make_mul(p, a->args[0], b->args[0]);
  }
  xnode *args[2] = {a, b};
  return mk(p, X_MUL, 0, 2, args);
}

xnode *x_bin(xpool *p, xkind k, xnode *a, xnode *b) {
  assert(k >= X_ADD && k <= X_OR);
  if (is_num(a) && is_num(b)) { /* fold(), without its general argument array: the hot case */
    double v[2] = {a->num, b->num};
    return x_num(p, op_value(k, 0, 2, v, 0));
  }
  xnode *args[2] = {a, b};
  switch (k) {
    case X_ADD:
      if (x_is_num(a, 0)) return b;
      if (x_is_num(b, 0)) return a;
      if (b->kind == X_NEG) return x_bin(p, X_SUB, a, b->args[0]);
      if (a->kind == X_NEG) return x_bin(p, X_SUB, b, a->args[0]);
      if (is_neg_num(b)) return x_bin(p, X_SUB, a, x_num(p, -b->num));
      if (is_neg_num(a)) return x_bin(p, X_SUB, b, x_num(p, -a->num));
      break;
    case X_SUB:
      if (x_is_num(b, 0)) return a;
      if (x_is_num(a, 0)) return make_neg(p, b);
      if (a == b) return x_num(p, 0);
      if (b->kind == X_NEG) return x_bin(p, X_ADD, a, b->args[0]);
      if (is_neg_num(b)) return x_bin(p, X_ADD, a, x_num(p, -b->num));
      break;
    case X_MUL:
      return make_mul(p, a, b);
    case X_DIV:
      if (x_is_num(b, 1)) return a;
      if (x_is_num(b, -1)) return make_neg(p, a);
      if (x_is_num(a, 0)) return x_num(p, 0); /* b is not a constant here */
      break;
    case X_POW:
      if (x_is_num(b, 1)) return a;
      if (x_is_num(b, 0) || x_is_num(a, 1)) return x_num(p, 1); /* as C's pow() */
      break;
    case X_AND:
      if (x_is_num(a, 0) || x_is_num(b, 0)) return x_num(p, 0);
      break;
    case X_OR:
      if ((is_num(a) && a->num != 0) || (is_num(b) && b->num != 0)) return x_num(p, 1);
      break;
    default:
      break;
  }
  return mk(p, k, 0, 2, args);
}

xnode *x_fn(xpool *p, xfn fn, int nargs, xnode **args) {
  assert(fn < FN__COUNT && nargs >= xfn_table[fn].min_args &&
         (xfn_table[fn].max_args < 0 || nargs <= xfn_table[fn].max_args));
  /* delay, rnd and gauss depend on time or history even with constant arguments */
  if (fn != FN_DELAY && fn != FN_RND && fn != FN_GAUSS) {
    int all = 1;
    for (int i = 0; i < nargs && all; i++) all = is_num(args[i]);
    if (all) return fold(p, X_FN, fn, nargs, args);
  }
  if (fn == FN_IF) {
    if (is_num(args[0])) return args[0]->num != 0 ? args[1] : args[2];
    if (args[1] == args[2]) return args[1];
  }
  if ((fn == FN_MIN || fn == FN_MAX) && nargs == 1) return args[0];
  return mk(p, X_FN, fn, nargs, args);
}

xnode *x_ufn(xpool *p, int ufn, int order, xnode *arg) {
  const xufn *f = xpool_ufn(p, ufn);
  assert(f && order >= 0);
  /* derivatives that vanish identically */
  if ((f->kind != UFN_POL && order >= 2) || (f->kind == UFN_POL && order >= f->n) ||
      (f->kind == UFN_TAB && order == 1 && f->n <= 1))
    return x_num(p, 0);
  if (is_num(arg)) return x_num(p, xufn_eval(f, order, arg->num));
  return intern(p, X_UFN, 0, 1, &arg, 0, 0, ufn, order);
}

xnode *x_add(xpool *p, xnode *a, xnode *b) { return x_bin(p, X_ADD, a, b); }
xnode *x_sub(xpool *p, xnode *a, xnode *b) { return x_bin(p, X_SUB, a, b); }
xnode *x_mul(xpool *p, xnode *a, xnode *b) { return x_bin(p, X_MUL, a, b); }
xnode *x_div(xpool *p, xnode *a, xnode *b) { return x_bin(p, X_DIV, a, b); }
xnode *x_neg(xpool *p, xnode *a) { return make_neg(p, a); }

static xnode *fn1(xpool *p, xfn fn, xnode *a) { return x_fn(p, fn, 1, &a); }
static xnode *xpow(xpool *p, xnode *a, xnode *b) { return x_bin(p, X_POW, a, b); }

/* ---- walking the DAG ------------------------------------------------------------------------ */

/* The fallback of a walk that finds every table of the pool lent out (see walktab): a hash map,
 * whose cost too follows the nodes visited. */
typedef struct idmap {
  uint32_t *keys; /* id + 1; 0 is an empty slot */
  idval *vals;
  uint32_t cap, count;
} idmap;

static uint32_t idmap_home(const idmap *m, uint32_t id) { return (id * 0x9E3779B1u) & (m->cap - 1); }

static idval *idmap_get(const idmap *m, uint32_t id) {
  if (!m->cap) return NULL;
  for (uint32_t i = idmap_home(m, id);; i = (i + 1) & (m->cap - 1)) {
    if (m->keys[i] == id + 1) return &m->vals[i];
    if (!m->keys[i]) return NULL;
  }
}

/* The slot of id, added (zeroed) when absent; *added tells which. Valid until the next put. */
static idval *idmap_put(idmap *m, uint32_t id, int *added) {
  if (2 * (m->count + 1) > m->cap) {
    idmap old = *m;
    m->cap = old.cap ? 2 * old.cap : 64;
    m->keys = xcalloc(m->cap, sizeof *m->keys);
    m->vals = xcalloc(m->cap, sizeof *m->vals);
    m->count = 0;
    for (uint32_t i = 0; i < old.cap; i++) {
      if (!old.keys[i]) continue;
      int dummy;
      *idmap_put(m, old.keys[i] - 1, &dummy) = old.vals[i];
    }
    free(old.keys);
    free(old.vals);
  }
  uint32_t i = idmap_home(m, id);
  while (m->keys[i] && m->keys[i] != id + 1) i = (i + 1) & (m->cap - 1);
  *added = !m->keys[i];
  if (*added) {
    m->keys[i] = id + 1;
    m->count++;
  }
  return &m->vals[i];
}

/* Adds id to a set; true when it was not there yet. */
static int idmap_add(idmap *m, uint32_t id) {
  int added;
  idmap_put(m, id, &added);
  return added;
}

static void idmap_free(idmap *m) {
  free(m->keys);
  free(m->vals);
  m->keys = NULL;
  m->vals = NULL;
  m->cap = m->count = 0;
}

/* What one walk knows: a table lent by the pool, or (t == NULL) a private map. */
typedef struct memo {
  xpool *p;
  walktab *t;
  idmap h;
} memo;

static void memo_open(memo *m, xpool *p) {
  m->p = p;
  m->t = NULL;
  memset(&m->h, 0, sizeof m->h);
  for (int i = 0; i < NWALKTAB; i++) {
    walktab *t = &p->walk[i];
    if (t->busy) continue;
    t->busy = 1;
    if (++t->epoch == 0) { /* wrapped: forget every stamp once */
      if (t->cap) memset(t->stamp, 0, sizeof(uint32_t) * t->cap);
      t->epoch = 1;
    }
    t->stack.n = 0;
    m->t = t;
    return;
  }
}

static void memo_close(memo *m) {
  if (m->t) m->t->busy = 0;
  else idmap_free(&m->h);
}

static inline idval *memo_get(const memo *m, uint32_t id) {
  const walktab *t = m->t;
  if (!t) return idmap_get(&m->h, id);
  return id < t->cap && t->stamp[id] == t->epoch ? &t->val[id] : NULL;
}

/* Room for id (nodes made during the walk have ids beyond the table). */
static void walktab_grow(walktab *t, uint32_t id, uint32_t count) {
  uint32_t cap = t->cap ? t->cap : 1024;
  while (cap <= id || cap < count) cap *= 2;
  t->stamp = xrealloc(t->stamp, sizeof(uint32_t) * cap);
  t->val = xrealloc(t->val, sizeof(idval) * cap);
  memset(t->stamp + t->cap, 0, sizeof(uint32_t) * (cap - t->cap));
  t->cap = cap;
}

/* The entry of id, added (zeroed) when absent; *added tells which. Valid until the next put. */
static inline idval *memo_put(memo *m, uint32_t id, int *added) {
  walktab *t = m->t;
  if (!t) return idmap_put(&m->h, id, added);
  if (id >= t->cap) walktab_grow(t, id, (uint32_t)m->p->count);
  *added = t->stamp[id] != t->epoch;
  if (*added) {
    t->stamp[id] = t->epoch;
    memset(&t->val[id], 0, sizeof(idval));
  }
  return &t->val[id];
}

/* Adds id to the set; true when it was not there yet. */
static inline int memo_add(memo *m, uint32_t id) {
  int added;
  memo_put(m, id, &added);
  return added;
}

/* An iterative walk's stack: the lent table's (kept between walks), or a private one. */
static nodestack *memo_stack(memo *m, nodestack *own) { return m->t ? &m->t->stack : own; }

/* True when some node reachable from e satisfies pred. Iterative, each node visited once. */
static int dag_any(const xnode *e, int (*pred)(const xnode *)) {
  idmap seen = {0};
  VEC(const xnode *) stack = {0};
  int found = 0;
  vec_push(stack, e);
  idmap_add(&seen, e->id);
  while (stack.n && !found) {
    const xnode *n = stack.v[--stack.n];
    if (pred(n)) found = 1;
    for (int i = 0; i < n->nargs; i++) {
      const xnode *c = n->args[i];
      if (idmap_add(&seen, c->id)) vec_push(stack, c);
    }
  }
  vec_free(stack);
  idmap_free(&seen);
  return found;
}

static int reads_past_or_random(const xnode *e) {
  return e->kind == X_FN && (e->fn == FN_DELAY || e->fn == FN_RND || e->fn == FN_GAUSS);
}
static int not_const_leaf(const xnode *e) {
  return e->kind == X_VAR || e->kind == X_TIME || reads_past_or_random(e);
}
static int time_leaf(const xnode *e) {
  return e->kind == X_TIME || (e->kind == X_FN && (e->fn == FN_RND || e->fn == FN_GAUSS));
}

int x_is_const(const xnode *e) { return is_num(e) || !dag_any(e, not_const_leaf); }
int x_reads_time(const xnode *e) { return dag_any(e, time_leaf); }

void x_foreach_var(xpool *p, xnode *e, void (*fn)(void *user, int var), void *user) {
  if (!e->vmask) return; /* reads no variable */
  memo seen;
  memo_open(&seen, p);
  nodestack own = {0}, *stack = memo_stack(&seen, &own);
  vec_push(*stack, e);
  memo_add(&seen, e->id);
  while (stack->n) {
    const xnode *n = stack->v[--stack->n];
    if (n->kind == X_VAR) fn(user, n->var);   /* hash-consing: one node per variable */
    for (int i = n->nargs - 1; i >= 0; i--) { /* reversed: visit left to right */
      const xnode *c = n->args[i];
      if (c->vmask && memo_add(&seen, c->id)) vec_push(*stack, c); /* no variable below: skip */
    }
  }
  vec_free(own);
  memo_close(&seen);
}

/* ---- derivatives ------------------------------------------------------------------------------ */

/* One differentiation engine for the three derivatives; they differ only at the leaves (and at
 * delay). */
typedef enum { D_VAR, D_TIME, D_TOTAL } dmode;

typedef struct dctx {
  xpool *p;
  dmode mode;
  int var;            /* D_VAR: the variable */
  const xenv *env;    /* D_TOTAL */
  int bad, bad_var;   /* D_TOTAL: a variable without derivative (or a circular definition) */
  VEC(int) expanding; /* D_TOTAL: definitions being expanded, to catch cycles */
  memo memo;          /* node id -> its derivative */
  uint32_t vbit;      /* D_VAR: the variable's bit in xnode.vmask (0: no variable at all) */
  xnode *zero, *one;
} dctx;

static xnode *d(dctx *c, xnode *e);

static int is_zero(const xnode *e) { return x_is_num(e, 0); }

/* D_TOTAL at a variable: its definition's derivative, or the variable holding its derivative. */
static xnode *d_total_var(dctx *c, int var) {
  const xenv *env = c->env;
  xnode *body = env->defbody ? env->defbody(env->user, var) : NULL;
  if (body) {
    for (int i = 0; i < c->expanding.n; i++) {
      if (c->expanding.v[i] == var) {
        if (!c->bad) c->bad = 1, c->bad_var = var;
        return c->zero;
      }
    }
    vec_push(c->expanding, var);
    xnode *r = d(c, body);
    c->expanding.n--;
    return r;
  }
  int dv = env->dvar ? env->dvar(env->user, var) : -1;
  if (dv < 0) {
    if (!c->bad) c->bad = 1, c->bad_var = var;
    return c->zero;
  }
  return x_var(c->p, dv);
}

/* d min(a[0..n)) from the arguments' derivatives da: the derivative of the selected argument,
 * chosen as min() chooses (the first of equal values). */
static xnode *d_minmax(dctx *c, xfn fn, int n, xnode **a, xnode **da) {
  if (n == 1) return da[0];
  xnode *rest = x_fn(c->p, fn, n - 1, a + 1);
  xnode *drest = d_minmax(c, fn, n - 1, a + 1, da + 1);
  if (da[0] == drest) return drest;
  xnode *args[3] = {x_bin(c->p, fn == FN_MIN ? X_LE : X_GE, a[0], rest), da[0], drest};
  return x_fn(c->p, FN_IF, 3, args);
}

/* delay(x, tau) is x(t - tau): d/dt = x'(t - tau) * (1 - dtau/dt). In D_TOTAL, x' is the total
 * derivative, as wanted. In D_TIME only x's explicit time dependence is taken (the delayed
 * variables are history, not the current variables that a partial holds fixed): that is exact
 * for a delayed function of time and the best a partial can say otherwise. */
static xnode *d_delay(dctx *c, xnode *e) {
  xpool *p = c->p;
  if (c->mode == D_VAR) return c->zero;
  xnode *dx = d(c, e->args[0]), *dtau = d(c, e->args[1]);
  if (is_zero(dx)) return c->zero;
  xnode *args[2] = {dx, e->args[1]};
  xnode *r = x_fn(p, FN_DELAY, 2, args);
  return is_zero(dtau) ? r : x_mul(p, r, x_sub(p, c->one, dtau));
}

/* The chain rule of built-in e, given the derivatives da of its arguments (not all zero). */
static xnode *d_fn_rule(dctx *c, xnode *e, xnode **da) {
  xpool *p = c->p;
  xnode **a = e->args, *u = a[0], *du = da[0];
  switch (e->fn) {
    case FN_SIN:
      return x_mul(p, fn1(p, FN_COS, u), du);
    case FN_COS:
      return x_mul(p, x_neg(p, fn1(p, FN_SIN, u)), du);
    case FN_TAN: {
      xnode *cu = fn1(p, FN_COS, u);
      return x_div(p, du, x_mul(p, cu, cu));
    }
    case FN_ASIN:
      return x_div(p, du, fn1(p, FN_SQRT, x_sub(p, c->one, x_mul(p, u, u))));
    case FN_ACOS:
      return x_neg(p, x_div(p, du, fn1(p, FN_SQRT, x_sub(p, c->one, x_mul(p, u, u)))));
    case FN_ATAN:
      return x_div(p, du, x_add(p, c->one, x_mul(p, u, u)));
    case FN_ATAN2: { /* atan2(y, x) */
      xnode *y = a[0], *x = a[1], *dy = da[0], *dx = da[1];
      return x_div(p, x_sub(p, x_mul(p, x, dy), x_mul(p, y, dx)), x_add(p, x_mul(p, x, x), x_mul(p, y, y)));
    }
    case FN_SINH:
      return x_mul(p, fn1(p, FN_COSH, u), du);
    case FN_COSH:
      return x_mul(p, fn1(p, FN_SINH, u), du);
    case FN_TANH:
      return x_mul(p, x_sub(p, c->one, x_mul(p, e, e)), du);
    case FN_EXP:
      return x_mul(p, e, du);
    case FN_LN:
      return x_div(p, du, u);
    case FN_LOG10:
      return x_div(p, du, x_mul(p, u, x_num(p, log(10.0))));
    case FN_SQRT:
      return x_div(p, du, x_mul(p, x_num(p, 2), e));
    case FN_ABS:
      return x_mul(p, fn1(p, FN_SGN, u), du);
    case FN_MIN:
    case FN_MAX:
      return d_minmax(c, e->fn, e->nargs, a, da);
    case FN_MOD: /* mod(x, y) = x - floor(x/y)*y */
      return x_sub(p, da[0], x_mul(p, fn1(p, FN_FLOOR, x_div(p, a[0], a[1])), da[1]));
    case FN_HYPOT:
      return x_div(p, x_add(p, x_mul(p, a[0], da[0]), x_mul(p, a[1], da[1])), e);
    case FN_IF: {
      xnode *args[3] = {a[0], da[1], da[2]};
      return x_fn(p, FN_IF, 3, args);
    }
    case FN_PULSE: { /* pulse depends on t - td */
      xnode *dp = x_fn(p, FN_DPULSE, e->nargs, a);
      return x_sub(p, x_mul(p, dp, da[0]), x_mul(p, dp, da[1]));
    }
    default:
      return c->zero;
  }
}

static xnode *d_fn(dctx *c, xnode *e) {
  switch (e->fn) {
    case FN_SGN:
    case FN_FLOOR:
    case FN_CEIL:
    case FN_STP:
    case FN_DPULSE:
    case FN_RND:
    case FN_GAUSS:
      return c->zero; /* piecewise constant */
    case FN_DELAY:
      return d_delay(c, e);
    default:
      break;
  }
  /* Pulse shape arguments (tr, tw, tf, T) are treated as constants: they are durations fixed
   * by the problem, and only t and td move the pulse along. */
  int nd = e->fn == FN_PULSE ? 2 : e->nargs;
  xnode *small[8], **da = nd <= 8 ? small : xmalloc((size_t)nd * sizeof *da);
  int all_zero = 1;
  for (int i = 0; i < nd; i++) {
    da[i] = d(c, e->args[i]);
    if (!is_zero(da[i])) all_zero = 0;
  }
  xnode *r = all_zero ? c->zero : d_fn_rule(c, e, da);
  if (da != small) free(da);
  return r;
}

static xnode *d_pow(dctx *c, xnode *e) {
  xpool *p = c->p;
  xnode *a = e->args[0], *b = e->args[1];
  xnode *da = d(c, a), *db = d(c, b);
  if (is_zero(da) && is_zero(db)) return c->zero;
  if (is_zero(db)) /* b*a^(b-1)*da: also right for a negative base */
    return x_mul(p, x_mul(p, b, xpow(p, a, x_sub(p, b, c->one))), da);
  xnode *lna = fn1(p, FN_LN, a);
  if (is_zero(da)) return x_mul(p, x_mul(p, e, lna), db);
  return x_mul(p, e, x_add(p, x_mul(p, db, lna), x_div(p, x_mul(p, b, da), a)));
}

static xnode *d_node(dctx *c, xnode *e) {
  xpool *p = c->p;
  switch (e->kind) {
    case X_NUM:
      return c->zero;
    case X_TIME:
      return c->mode == D_VAR ? c->zero : c->one;
    case X_VAR:
      if (c->mode == D_VAR) return e->var == c->var ? c->one : c->zero;
      if (c->mode == D_TIME) return c->zero;
      return d_total_var(c, e->var);
    case X_NEG:
      return x_neg(p, d(c, e->args[0]));
    case X_ADD:
      return x_add(p, d(c, e->args[0]), d(c, e->args[1]));
    case X_SUB:
      return x_sub(p, d(c, e->args[0]), d(c, e->args[1]));
    case X_MUL: {
      xnode *a = e->args[0], *b = e->args[1];
      return x_add(p, x_mul(p, d(c, a), b), x_mul(p, a, d(c, b)));
    }
    case X_DIV: { /* (da - (a/b)*db) / b, reusing e = a/b */
      xnode *da = d(c, e->args[0]), *db = d(c, e->args[1]);
      if (is_zero(da) && is_zero(db)) return c->zero;
      return x_div(p, x_sub(p, da, x_mul(p, e, db)), e->args[1]);
    }
    case X_POW:
      return d_pow(c, e);
    case X_UFN: {
      xnode *du = d(c, e->args[0]);
      if (is_zero(du)) return c->zero;
      return x_mul(p, x_ufn(p, e->u.ufn, e->u.order + 1, e->args[0]), du);
    }
    case X_FN:
      return d_fn(c, e);
    default:
      return c->zero; /* X_NOT, comparisons, logic: piecewise constant */
  }
}

static void consts(xpool *p) {
  x_num(p, 0);
  x_num(p, 1);
}

/* The partial derivative of e with respect to a variable that e does not read. Only the leaves
 * of D_VAR look at the variable, and they all give zero here, so this is one node whatever the
 * variable: the pool keeps it. (It is mostly 0, sometimes -0 or a node like if(c, -0, 0), which
 * is why it is computed by the same rules rather than taken to be 0.) */
static xnode *d_absent(xpool *p, xnode *e) {
  if (!e->nargs) return p->num0; /* X_NUM, X_TIME, another X_VAR */
  if (e->id < p->zd_cap && p->zd[e->id]) return p->zd[e->id];
  dctx z = {.p = p, .mode = D_VAR, .var = -1, .vbit = 0, .zero = p->num0, .one = p->num1};
  xnode *r = d_node(&z, e); /* its d() calls come back here: vbit 0 matches no node */
  if (e->id >= p->zd_cap) {
    uint32_t cap = p->zd_cap ? p->zd_cap : 1024;
    while (cap <= e->id || cap < (uint32_t)p->count) cap *= 2;
    p->zd = xrealloc(p->zd, sizeof(xnode *) * cap);
    memset(p->zd + p->zd_cap, 0, sizeof(xnode *) * (cap - p->zd_cap));
    p->zd_cap = cap;
  }
  p->zd[e->id] = r;
  return r;
}

/* Memoised by node id, so a DAG costs its number of distinct nodes; with respect to one
 * variable, the subexpressions that cannot read it are not walked. */
static xnode *d(dctx *c, xnode *e) {
  if (c->mode == D_VAR) {
    if (!(e->vmask & c->vbit)) return d_absent(c->p, e);
    if (e->kind == X_VAR) return e->var == c->var ? c->one : c->zero; /* as d_node, no memo needed */
  }
  idval *known = memo_get(&c->memo, e->id);
  if (known) return known->node;
  xnode *r = d_node(c, e);
  int added;
  memo_put(&c->memo, e->id, &added)->node = r;
  return r;
}

static xnode *differentiate(dctx *c, xnode *e) {
  consts(c->p);
  c->zero = c->p->num0;
  c->one = c->p->num1;
  if (c->mode == D_VAR && !(e->vmask & c->vbit)) return d_absent(c->p, e);
  memo_open(&c->memo, c->p);
  xnode *r = d(c, e);
  memo_close(&c->memo);
  vec_free(c->expanding);
  return r;
}

/* ---- substitution ---------------------------------------------------------------------------- */

typedef struct sctx {
  xpool *p;
  xnode *(*map)(void *user, int var);
  void *user;
  memo memo;
} sctx;

static xnode *subst(sctx *c, xnode *e) {
  idval *known = memo_get(&c->memo, e->id);
  if (known) return known->node;
  xnode *r = e;
  if (e->kind == X_VAR) {
    xnode *m = c->map(c->user, e->var);
    if (m) r = m;
  } else if (e->nargs) {
    xnode *args[64];
    xnode **a = e->nargs <= 64 ? args : xmalloc(sizeof(xnode *) * e->nargs);
    int changed = 0;
    for (int i = 0; i < e->nargs; i++) {
      a[i] = subst(c, e->args[i]);
      changed |= a[i] != e->args[i];
    }
    if (changed) {
      if (e->kind == X_FN) r = x_fn(c->p, (xfn)e->fn, e->nargs, a);
      else if (e->kind == X_UFN) r = x_ufn(c->p, e->u.ufn, e->u.order, a[0]);
      else if (e->nargs == 1) r = x_un(c->p, (xkind)e->kind, a[0]);
      else r = x_bin(c->p, (xkind)e->kind, a[0], a[1]);
    }
    if (a != args) free(a);
  }
  int added;
  memo_put(&c->memo, e->id, &added)->node = r;
  return r;
}

xnode *x_subst(xpool *p, xnode *e, xnode *(*map)(void *user, int var), void *user) {
  sctx c = {.p = p, .map = map, .user = user};
  memo_open(&c.memo, p);
  xnode *r = subst(&c, e);
  memo_close(&c.memo);
  return r;
}

xnode *x_diff(xpool *p, xnode *e, int var) {
  dctx c = {.p = p, .mode = D_VAR, .var = var, .vbit = 1u << ((unsigned)var & 31u)};
  return differentiate(&c, e);
}

xnode *x_diff_time(xpool *p, xnode *e) {
  dctx c = {.p = p, .mode = D_TIME};
  return differentiate(&c, e);
}

/* The chain rule applied once over the whole expression gives the same result as
 * x_diff_time(e) + sum of x_diff(e, v) * dv/dt, in one pass instead of one per variable. */
xnode *x_ddt(xpool *p, xnode *e, const xenv *env, int *bad_var) {
  dctx c = {.p = p, .mode = D_TOTAL, .env = env};
  xnode *r = differentiate(&c, e);
  if (c.bad) {
    if (bad_var) *bad_var = c.bad_var;
    return NULL;
  }
  return r;
}

/* ---- tree evaluation ----------------------------------------------------------------------- */

typedef struct evalctx {
  xpool *p;
  const xeval *ev;
  memo val; /* node id -> value */
} evalctx;

static double eval_node(evalctx *c, const xnode *e) {
  idval *known = memo_get(&c->val, e->id);
  if (known) return known->num;
  const xeval *ev = c->ev;
  double r;
  switch (e->kind) {
    case X_NUM:
      r = e->num;
      break;
    case X_VAR:
      r = ev->vars[e->var];
      break;
    case X_TIME:
      r = ev->time;
      break;
    case X_UFN:
      r = xufn_eval(c->p->ufns.v[e->u.ufn], e->u.order, eval_node(c, e->args[0]));
      break;
    default: {
      double small[8] = {0}, *v = e->nargs <= 8 ? small : xmalloc(e->nargs * sizeof *v);
      for (int i = 0; i < e->nargs; i++) v[i] = eval_node(c, e->args[i]);
      if (e->kind == X_FN && e->fn == FN_DELAY)
        r = ev->delay ? ev->delay(ev->user, e->args[0], ev->time - v[1]) : v[0];
      else
        r = op_value(e->kind, e->fn, e->nargs, v, ev->time);
      if (v != small) free(v);
      break;
    }
  }
  int added;
  memo_put(&c->val, e->id, &added)->num = r;
  return r;
}

/* Shared nodes are evaluated once per call (a memo by id), so a DAG is not walked as a tree. */
double x_eval(xpool *p, xnode *e, const xeval *ev) {
  evalctx c = {.p = p, .ev = ev};
  memo_open(&c.val, p);
  double r = eval_node(&c, e);
  memo_close(&c.val);
  return r;
}

/* ---- compiled programs ------------------------------------------------------------------------ */

/* One instruction per non-constant node, in an order where arguments come first; one register
 * per node. Constants live in registers filled at compile time. */
typedef struct xinsn {
  uint8_t kind, fn; /* xkind, xfn */
  uint16_t n;       /* X_FN: argument count */
  int32_t dst;
  int32_t a; /* first argument register; X_VAR: the variable; X_FN: offset in args */
  int32_t b; /* second argument register (= a for unary); X_UFN: index in ufns */
  int32_t c; /* X_UFN: derivative order; FN_DELAY: index in delays */
} xinsn;

struct xprog {
  arena mem;
  xinsn *code;   /* owned (malloc): the compiler's buffer, handed over rather than copied */
  int ncode;
  double *regs;
  int nregs;
  int32_t *args; /* X_FN argument registers; owned (malloc) like code */
  int32_t *outs; /* register of each output */
  int nout;
  xufn *ufns;           /* copies, so the pool may go */
  const xnode **delays; /* x argument of each delay, handed to xeval.delay */
  double *scratch;      /* X_FN argument values, as many as the widest call */
};

typedef struct compiler {
  xpool *p;
  memo reg; /* node id -> its register, once emitted */
  int nregs;
  VEC(xinsn) code;
  VEC(int32_t) args;
  VEC(int32_t) const_reg;
  VEC(double) const_val;
  VEC(const xnode *) delays;
  VEC(int) ufn_src; /* pool index of each copied ufn */
  int *ufn_map;     /* pool ufn index -> program index, -1 */
  int max_args;
  VEC(struct cframe { const xnode *e; int next; }) st; /* compile_root's stack, kept across roots */
} compiler;

/* Register of an emitted node, -1 when not emitted yet. */
static int32_t reg_of(const compiler *k, const xnode *e) {
  const idval *v = memo_get(&k->reg, e->id);
  return v ? v->reg : -1;
}

static void emit(compiler *k, const xnode *e) {
  int r = k->nregs++, added;
  memo_put(&k->reg, e->id, &added)->reg = r;
  if (e->kind == X_NUM) {
    vec_push(k->const_reg, r);
    vec_push(k->const_val, e->num);
    return;
  }
  xinsn in = {.kind = e->kind, .fn = e->fn, .n = e->nargs, .dst = r};
  switch (e->kind) {
    case X_VAR:
      in.a = e->var;
      break;
    case X_TIME:
      break;
    case X_UFN: {
      int u = e->u.ufn;
      if (k->ufn_map[u] < 0) {
        k->ufn_map[u] = k->ufn_src.n;
        vec_push(k->ufn_src, u);
      }
      in.a = reg_of(k, e->args[0]);
      in.b = k->ufn_map[u];
      in.c = e->u.order;
      break;
    }
    case X_FN:
      in.a = k->args.n;
      for (int i = 0; i < e->nargs; i++) vec_push(k->args, reg_of(k, e->args[i]));
      if (e->nargs > k->max_args) k->max_args = e->nargs;
      if (e->fn == FN_DELAY) {
        in.c = k->delays.n;
        vec_push(k->delays, e->args[0]);
      }
      break;
    default:
      in.a = reg_of(k, e->args[0]);
      in.b = e->nargs > 1 ? reg_of(k, e->args[1]) : in.a;
      break;
  }
  vec_push(k->code, in);
}

/* Iterative post-order walk from root: arguments are emitted before their user. */
static void compile_root(compiler *k, const xnode *root) {
  if (reg_of(k, root) >= 0) return;
  k->st.n = 0;
  vec_push(k->st, ((struct cframe){root, 0}));
  while (k->st.n) {
    struct cframe *f = &k->st.v[k->st.n - 1];
    if (f->next < f->e->nargs) {
      const xnode *c = f->e->args[f->next++];
      if (reg_of(k, c) < 0) vec_push(k->st, ((struct cframe){c, 0}));
    } else {
      emit(k, f->e);
      k->st.n--;
    }
  }
}

/* Copies n elements of size sz into the program's arena. */
static void *prog_copy(xprog *g, const void *src, int n, size_t sz) {
  size_t bytes = (size_t)(n > 0 ? n : 1) * sz;
  void *d = arena_alloc(&g->mem, bytes);
  if (n > 0) memcpy(d, src, (size_t)n * sz);
  return d;
}

/* How far the compiler had got: the program of the roots compiled so far. */
typedef struct cmark {
  int ncode, nargs, nregs, nconst, ndelays, nufns, max_args;
} cmark;

static cmark compiler_mark(const compiler *k) {
  cmark m = {k->code.n, k->args.n, k->nregs, k->const_reg.n, k->delays.n, k->ufn_src.n, k->max_args};
  return m;
}

/* The program of outs[0..nout), all compiled by the time of mark m. With take, the compiler's
 * code and argument buffers are handed over (the compiler is done with them); else copied. */
static xprog *make_prog(compiler *k, const cmark *m, int nout, xnode *const *outs, int take) {
  xpool *p = k->p;
  xprog *g = xcalloc(1, sizeof *g);
  arena_init(&g->mem);
  g->ncode = m->ncode;
  if (take) {
    g->code = m->ncode ? xrealloc(k->code.v, sizeof(xinsn) * (size_t)m->ncode) : NULL;
    g->args = m->nargs ? xrealloc(k->args.v, sizeof(int32_t) * (size_t)m->nargs) : NULL;
    if (!m->ncode) free(k->code.v);
    if (!m->nargs) free(k->args.v);
    k->code.v = NULL;
    k->args.v = NULL;
    k->code.n = k->code.cap = k->args.n = k->args.cap = 0;
  } else {
    g->code = m->ncode ? xmalloc(sizeof(xinsn) * (size_t)m->ncode) : NULL;
    g->args = m->nargs ? xmalloc(sizeof(int32_t) * (size_t)m->nargs) : NULL;
    if (m->ncode) memcpy(g->code, k->code.v, sizeof(xinsn) * (size_t)m->ncode);
    if (m->nargs) memcpy(g->args, k->args.v, sizeof(int32_t) * (size_t)m->nargs);
  }
  g->delays = prog_copy(g, k->delays.v, m->ndelays, sizeof(const xnode *));
  g->nregs = m->nregs;
  g->regs = arena_alloc(&g->mem, (size_t)(m->nregs > 0 ? m->nregs : 1) * sizeof(double));
  for (int i = 0; i < m->nconst; i++) g->regs[k->const_reg.v[i]] = k->const_val.v[i];
  g->nout = nout;
  g->outs = arena_alloc(&g->mem, (size_t)(nout > 0 ? nout : 1) * sizeof(int32_t));
  for (int i = 0; i < nout; i++) g->outs[i] = reg_of(k, outs[i]);
  g->ufns = arena_alloc(&g->mem, (size_t)(m->nufns > 0 ? m->nufns : 1) * sizeof(xufn));
  for (int i = 0; i < m->nufns; i++) ufn_copy(&g->mem, &g->ufns[i], p->ufns.v[k->ufn_src.v[i]]);
  g->scratch = arena_alloc(&g->mem, (size_t)m->max_args * sizeof(double));
  return g;
}

xprog *xprog_compile_split(xpool *p, int nout, xnode *const *outs, int nfirst, xprog **first) {
  compiler k = {.p = p, .max_args = 2};
  memo_open(&k.reg, p);
  k.ufn_map = xmalloc((size_t)(p->ufns.n > 0 ? p->ufns.n : 1) * sizeof *k.ufn_map);
  for (int i = 0; i < p->ufns.n; i++) k.ufn_map[i] = -1;
  if (!first) nfirst = 0;
  for (int i = 0; i < nfirst; i++) compile_root(&k, outs[i]);
  /* compiling the first roots alone would have stopped here, with this very code and registers */
  cmark at = compiler_mark(&k);
  if (first) *first = make_prog(&k, &at, nfirst, outs, 0);
  for (int i = nfirst; i < nout; i++) compile_root(&k, outs[i]);
  cmark end = compiler_mark(&k);
  xprog *g = make_prog(&k, &end, nout, outs, 1);

  memo_close(&k.reg);
  vec_free(k.st);
  free(k.ufn_map);
  vec_free(k.code);
  vec_free(k.args);
  vec_free(k.const_reg);
  vec_free(k.const_val);
  vec_free(k.delays);
  vec_free(k.ufn_src);
  return g;
}

xprog *xprog_compile(xpool *p, int nout, xnode *const *outs) { return xprog_compile_split(p, nout, outs, 0, NULL); }

void xprog_free(xprog *g) {
  if (!g) return;
  free(g->code);
  free(g->args);
  arena_free(&g->mem);
  free(g);
}

int xprog_size(const xprog *g) { return g->ncode; }

void xprog_eval(xprog *g, const xeval *ev, double *out) {
  double *r = g->regs, *v = g->scratch;
  const xinsn *in = g->code, *end = g->code + g->ncode;
  for (; in < end; in++) {
    switch (in->kind) {
      case X_VAR:
        r[in->dst] = ev->vars[in->a];
        break;
      case X_TIME:
        r[in->dst] = ev->time;
        break;
      case X_NEG:
        r[in->dst] = -r[in->a];
        break;
      case X_ADD:
        r[in->dst] = r[in->a] + r[in->b];
        break;
      case X_SUB:
        r[in->dst] = r[in->a] - r[in->b];
        break;
      case X_MUL:
        r[in->dst] = r[in->a] * r[in->b];
        break;
      case X_DIV:
        r[in->dst] = r[in->a] / r[in->b];
        break;
      case X_UFN:
        r[in->dst] = xufn_eval(&g->ufns[in->b], in->c, r[in->a]);
        break;
      case X_FN: {
        const int32_t *ai = g->args + in->a;
        for (int i = 0; i < in->n; i++) v[i] = r[ai[i]];
        if (in->fn == FN_DELAY)
          r[in->dst] = ev->delay ? ev->delay(ev->user, g->delays[in->c], ev->time - v[1]) : v[0];
        else
          r[in->dst] = op_value(X_FN, in->fn, in->n, v, ev->time);
        break;
      }
      default:
        v[0] = r[in->a];
        v[1] = r[in->b];
        r[in->dst] = op_value(in->kind, 0, 2, v, ev->time);
        break;
    }
  }
  for (int i = 0; i < g->nout; i++) out[i] = r[g->outs[i]];
}

/* ---- printing ----------------------------------------------------------------------------------- */

enum { P_OR = 1, P_AND, P_CMP, P_ADD, P_MUL, P_UNARY, P_POW, P_ATOM };

static const char *const op_text[X__COUNT] = {
    [X_NEG] = "-", [X_NOT] = "!", [X_ADD] = "+", [X_SUB] = "-", [X_MUL] = "*",
    [X_DIV] = "/", [X_POW] = "^", [X_LT] = "<",  [X_LE] = "<=", [X_GT] = ">",
    [X_GE] = ">=", [X_EQ] = "==", [X_NE] = "!=", [X_AND] = "&", [X_OR] = "|",
};

static int prec(const xnode *e) {
  switch (e->kind) {
    case X_NUM:
      return signbit(e->num) ? P_UNARY : P_ATOM; /* printed with a leading '-' */
    case X_NEG:
    case X_NOT:
      return P_UNARY;
    case X_ADD:
    case X_SUB:
      return P_ADD;
    case X_MUL:
    case X_DIV:
      return P_MUL;
    case X_POW:
      return P_POW;
    case X_LT:
    case X_LE:
    case X_GT:
    case X_GE:
    case X_EQ:
    case X_NE:
      return P_CMP;
    case X_AND:
      return P_AND;
    case X_OR:
      return P_OR;
    default:
      return P_ATOM;
  }
}

/* Least precedence each operand of a binary node needs to go without parentheses: + - * / & |
 * associate to the left, ^ to the right, comparisons not at all. */
static int left_need(const xnode *e) {
  int pe = prec(e);
  return e->kind == X_POW ? P_POW + 1 : pe == P_CMP ? P_CMP + 1 : pe;
}
static int right_need(const xnode *e) { return e->kind == X_POW ? P_POW : prec(e) + 1; }

/* Whether e, printed where precedence `need` is required, begins with '-'. Such a right operand
 * gets parentheses anyway, so that no `a--b` or `a*-b` is ever written. */
static int leading_minus(const xnode *e, int need) {
  if (prec(e) < need) return 0;
  if (e->kind == X_NEG || (e->kind == X_NUM && signbit(e->num))) return 1;
  if (e->nargs == 2 && e->kind != X_FN) return leading_minus(e->args[0], left_need(e));
  return 0;
}

typedef struct printer {
  xpool *p;
  strbuf *sb;
  xname_fn name;
  void *user;
} printer;

static void pr(printer *o, const xnode *e, int need);

static void pr_operand(printer *o, const xnode *e, int need) {
  if (leading_minus(e, need)) {
    sb_putc(o->sb, '(');
    pr(o, e, 0);
    sb_putc(o->sb, ')');
  } else {
    pr(o, e, need);
  }
}

static void pr_call(printer *o, const xnode *e) {
  sb_putc(o->sb, '(');
  for (int i = 0; i < e->nargs; i++) {
    if (i) sb_puts(o->sb, ", ");
    pr(o, e->args[i], 0);
  }
  sb_putc(o->sb, ')');
}

static void pr(printer *o, const xnode *e, int need) {
  strbuf *sb = o->sb;
  int paren = prec(e) < need;
  if (paren) sb_putc(sb, '(');
  switch (e->kind) {
    case X_NUM: {
      char buf[40];
      fmt_num(buf, sizeof buf, e->num);
      sb_puts(sb, buf);
      break;
    }
    case X_VAR:
      if (o->name)
        o->name(o->user, e->var, sb);
      else
        sb_printf(sb, "x%d", e->var);
      break;
    case X_TIME:
      sb_puts(sb, "time");
      break;
    case X_NEG:
    case X_NOT:
      sb_puts(sb, op_text[e->kind]);
      pr_operand(o, e->args[0], P_UNARY);
      break;
    case X_FN:
      sb_puts(sb, xfn_table[e->fn].name);
      pr_call(o, e);
      break;
    case X_UFN: {
      const xufn *f = xpool_ufn(o->p, e->u.ufn);
      sb_puts(sb, f && f->name ? f->name : "?");
      for (int i = 0; i < e->u.order; i++) sb_putc(sb, '\'');
      pr_call(o, e);
      break;
    }
    default:
      pr(o, e->args[0], left_need(e));
      sb_puts(sb, op_text[e->kind]);
      pr_operand(o, e->args[1], right_need(e));
      break;
  }
  if (paren) sb_putc(sb, ')');
}

void x_print(xpool *p, const xnode *e, strbuf *sb, xname_fn name, void *user) {
  printer o = {p, sb, name, user};
  pr(&o, e, 0);
}
