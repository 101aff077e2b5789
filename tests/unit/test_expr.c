/* test_expr.c — unit tests of the expression engine (src/expr.c): hash-consing, folding and
 * simplification, printing, user functions, derivatives against finite differences, x_ddt, and
 * compiled programs against tree evaluation.
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "expr.h"
#include "test.h"

/* ---- helpers -------------------------------------------------------------------------------- */

/* A fixed-seed splitmix64 generator, so every run tests the same points. */
typedef struct rng {
  uint64_t s;
} rng;

static uint64_t rng_next(rng *r) {
  uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
static double rng_unit(rng *r) { return (double)(rng_next(r) >> 11) * 0x1.0p-53; }
static double rng_range(rng *r, double lo, double hi) { return lo + (hi - lo) * rng_unit(r); }
static int rng_int(rng *r, int n) { return (int)(rng_next(r) % (uint64_t)n); }

static const char *const var_names[] = {"x", "y", "z", "a", "b", "c"};

static void name_var(void *user, int var, strbuf *sb) {
  (void)user;
  if (var >= 0 && var < 6)
    sb_puts(sb, var_names[var]);
  else
    sb_printf(sb, "v%d", var);
}

/* Printed form of e (with the names above), in a buffer the caller frees. */
static char *show(xpool *p, const xnode *e) {
  strbuf sb = {0};
  x_print(p, e, &sb, name_var, NULL);
  return sb_take(&sb);
}

#define CHECK_PRINT(p, e, expected) \
  do {                              \
    char *s_ = show((p), (e));      \
    CHECK_STR(s_, (expected));      \
    free(s_);                       \
  } while (0)

static double eval_at(xpool *p, xnode *e, const double *vars, double t) {
  xeval ev = {vars, t, NULL, NULL};
  return x_eval(p, e, &ev);
}

static double eval0(xpool *p, xnode *e) {
  double vars[16] = {0};
  return eval_at(p, e, vars, 0);
}

static xnode *fn_n(xpool *p, xfn fn, int n, ...) {
  xnode *args[8];
  va_list ap;
  va_start(ap, n);
  for (int i = 0; i < n; i++) args[i] = va_arg(ap, xnode *);
  va_end(ap);
  return x_fn(p, fn, n, args);
}
#define FN1(p, f, a) fn_n((p), (f), 1, (a))
#define FN2(p, f, a, b) fn_n((p), (f), 2, (a), (b))
#define FN3(p, f, a, b, c) fn_n((p), (f), 3, (a), (b), (c))

static xnode *num(xpool *p, double v) { return x_num(p, v); }
static xnode *pw(xpool *p, xnode *a, xnode *b) { return x_bin(p, X_POW, a, b); }

/* Value of a folded constant expression, NaN when it did not fold. */
static double folded(const xnode *e) { return e->kind == X_NUM ? e->num : NAN; }

/* Same bits, or both NaN (the sign and payload of a NaN carry no meaning). */
static int same_value(double a, double b) {
  if (isnan(a) && isnan(b)) return 1;
  return memcmp(&a, &b, sizeof a) == 0;
}

static int tab_ufn(xpool *p) {
  double xs[] = {-1, 0, 1, 1, 3}, ys[] = {0, 2, 1, 4, -2};
  xufn f = {.name = "tb", .kind = UFN_TAB, .n = 5, .x = xs, .y = ys};
  return xpool_add_ufn(p, &f);
}
static int lin_ufn(xpool *p) {
  xufn f = {.name = "ln1", .kind = UFN_LIN, .a = 1, .b = 2, .l = -1, .u = 2, .sl = 0.5, .su = -1};
  return xpool_add_ufn(p, &f);
}
static int pol_ufn(xpool *p) {
  double c[] = {1, -2, 3, 0.5};
  xufn f = {.name = "pl", .kind = UFN_POL, .n = 4, .c = c};
  return xpool_add_ufn(p, &f);
}

/* ---- hash-consing ---------------------------------------------------------------------------- */

static void test_hashcons(void) {
  xpool *p = xpool_new();
  CHECK(xpool_count(p) == 0);
  xnode *x = x_var(p, 0), *y = x_var(p, 1);
  CHECK(x->id == 0 && y->id == 1 && xpool_count(p) == 2);
  CHECK(x_var(p, 0) == x);
  CHECK(x_var(p, 1) == y);
  CHECK(x_num(p, 2.5) == x_num(p, 2.5));
  CHECK(x_num(p, 2.5) != x_num(p, 2.25));
  CHECK(x_time(p) == x_time(p));
  xnode *s = x_add(p, x, y);
  CHECK(x_add(p, x_var(p, 0), x_var(p, 1)) == s);
  CHECK(x_add(p, y, x) != s); /* no reordering of sums: printing keeps the user's order */
  CHECK(x_sub(p, x, y) != s);
  xnode *f = FN1(p, FN_SIN, s);
  CHECK(FN1(p, FN_SIN, x_add(p, x, y)) == f);
  CHECK(FN1(p, FN_COS, s) != f);
  CHECK(FN2(p, FN_MIN, x, y) != FN2(p, FN_MAX, x, y));
  CHECK(FN2(p, FN_MIN, x, y) != FN3(p, FN_MIN, x, y, x));
  int u = pol_ufn(p);
  CHECK(x_ufn(p, u, 0, x) == x_ufn(p, u, 0, x));
  CHECK(x_ufn(p, u, 1, x) != x_ufn(p, u, 0, x));
  /* ids are dense and in creation order */
  int before = xpool_count(p);
  xnode *n1 = x_mul(p, s, f);
  CHECK((int)n1->id == before && xpool_count(p) == before + 1);
  CHECK(x_mul(p, s, f) == n1 && xpool_count(p) == before + 1);
  /* many nodes: the table grows and identity survives */
  xnode *nodes[5000];
  for (int i = 0; i < 5000; i++) nodes[i] = x_add(p, x_var(p, i + 10), x_num(p, i));
  int same = 1;
  for (int i = 0; i < 5000; i++) same &= x_add(p, x_var(p, i + 10), x_num(p, i)) == nodes[i];
  CHECK(same);
  int dense = 1;
  for (int i = 1; i < 5000; i++) dense &= nodes[i]->id > nodes[i - 1]->id;
  CHECK(dense && (int)nodes[4999]->id < xpool_count(p));
  xpool_free(p);
}

/* ---- simplification -------------------------------------------------------------------------- */

static void test_simplify(void) {
  xpool *p = xpool_new();
  xnode *x = x_var(p, 0), *y = x_var(p, 1), *z = x_var(p, 2);
  xnode *zero = num(p, 0), *one = num(p, 1);
  CHECK(x_mul(p, x, zero) == zero);
  CHECK(x_mul(p, zero, x) == zero);
  CHECK(x_mul(p, one, x) == x);
  CHECK(x_mul(p, x, one) == x);
  CHECK(x_add(p, x, zero) == x);
  CHECK(x_add(p, zero, x) == x);
  CHECK(x_sub(p, x, zero) == x);
  CHECK(x_sub(p, zero, x) == x_neg(p, x));
  CHECK_PRINT(p, x_sub(p, zero, x), "-x");
  CHECK(x_sub(p, x, x) == zero);
  CHECK(x_sub(p, x_add(p, x, y), x_add(p, x, y)) == zero);
  CHECK(x_div(p, x, one) == x);
  CHECK(x_div(p, zero, x) == zero);
  CHECK(isnan(folded(x_div(p, zero, zero)))); /* 0/0 folds to NaN, not to 0 */
  CHECK(x_neg(p, x_neg(p, x)) == x);
  CHECK(x_un(p, X_NEG, x_un(p, X_NEG, y)) == y);
  CHECK(pw(p, x, one) == x);
  CHECK(pw(p, x, zero) == one);
  CHECK(pw(p, one, x) == one);
  CHECK(x_neg(p, num(p, 3)) == num(p, -3));
  CHECK(x_mul(p, num(p, -1), x) == x_neg(p, x));
  CHECK(x_mul(p, x, num(p, -1)) == x_neg(p, x));
  CHECK_PRINT(p, x_mul(p, num(p, -1), x), "-x");
  CHECK(x_add(p, x, x_neg(p, y)) == x_sub(p, x, y));
  CHECK_PRINT(p, x_add(p, x, x_neg(p, y)), "x-y");
  CHECK(x_sub(p, x, x_neg(p, y)) == x_add(p, x, y));
  CHECK_PRINT(p, x_sub(p, x, x_neg(p, y)), "x+y");
  CHECK_PRINT(p, x_add(p, x, num(p, -3)), "x-3");
  CHECK_PRINT(p, x_sub(p, x, num(p, -3)), "x+3");
  xnode *six_x = x_mul(p, num(p, 6), x);
  CHECK(x_mul(p, num(p, 2), x_mul(p, num(p, 3), x)) == six_x);
  CHECK(x_mul(p, x_mul(p, num(p, 3), x), num(p, 2)) == six_x);
  CHECK(x_mul(p, num(p, 2), x_mul(p, x, num(p, 3))) == six_x);
  CHECK(x_mul(p, x, num(p, 6)) == six_x);
  CHECK_PRINT(p, six_x, "6*x");
  CHECK(x_mul(p, num(p, 0.5), x_mul(p, num(p, 2), x)) == x);
  CHECK(x_neg(p, six_x) == x_mul(p, num(p, -6), x));
  CHECK(x_mul(p, x_neg(p, x), x_neg(p, y)) == x_mul(p, x, y));
  CHECK(x_mul(p, num(p, 2), x_neg(p, y)) == x_mul(p, num(p, -2), y));
  CHECK(x_div(p, x, num(p, -1)) == x_neg(p, x));
  /* constructors leave no simplifiable pattern behind in a chain */
  CHECK(x_add(p, x_mul(p, zero, y), x_mul(p, one, z)) == z);
  /* logic and conditionals */
  CHECK(x_bin(p, X_AND, zero, x) == zero);
  CHECK(x_bin(p, X_AND, x, zero) == zero);
  CHECK(x_bin(p, X_OR, num(p, 2), x) == one);
  CHECK(x_bin(p, X_OR, x, num(p, -0.5)) == one);
  CHECK(FN3(p, FN_IF, one, x, y) == x);
  CHECK(FN3(p, FN_IF, num(p, -2), x, y) == x);
  CHECK(FN3(p, FN_IF, zero, x, y) == y);
  CHECK(FN3(p, FN_IF, z, x, x) == x);
  CHECK(FN1(p, FN_MIN, x) == x);
  CHECK(FN1(p, FN_MAX, y) == y);
  /* delay, rnd and gauss are never folded */
  xnode *dl = FN2(p, FN_DELAY, num(p, 2), num(p, 1));
  CHECK(dl->kind == X_FN && dl->fn == FN_DELAY);
  CHECK(FN2(p, FN_RND, num(p, 1), num(p, 2))->kind == X_FN);
  CHECK(FN2(p, FN_GAUSS, num(p, 1), num(p, 2))->kind == X_FN);
  /* user functions: constant argument folds, vanishing derivatives are 0 */
  int tb = tab_ufn(p), ln = lin_ufn(p), pl = pol_ufn(p);
  CHECK(folded(x_ufn(p, tb, 0, num(p, 0.5))) == 1.5);
  CHECK(x_ufn(p, tb, 2, x) == zero);
  CHECK(x_ufn(p, ln, 2, x) == zero);
  CHECK(x_ufn(p, pl, 4, x) == zero);
  CHECK(x_ufn(p, pl, 3, x)->kind == X_UFN);
  double px[] = {2}, py[] = {7};
  xufn one_point = {.name = "k", .kind = UFN_TAB, .n = 1, .x = px, .y = py};
  int k1 = xpool_add_ufn(p, &one_point);
  CHECK(x_ufn(p, k1, 1, x) == zero);
  CHECK(eval0(p, x_ufn(p, k1, 0, x)) == 7);
  xpool_free(p);
}

/* ---- constant folding against libm ------------------------------------------------------------ */

static double fold1(xpool *p, xfn fn, double a) { return folded(FN1(p, fn, num(p, a))); }
static double fold2(xpool *p, xfn fn, double a, double b) { return folded(FN2(p, fn, num(p, a), num(p, b))); }
static double foldb(xpool *p, xkind k, double a, double b) {
  return folded(x_bin(p, k, num(p, a), num(p, b)));
}
static double fold_pulse(xpool *p, xfn fn, double t, double td, double tr, double tw, double tf, double per) {
  xnode *a[6] = {num(p, t), num(p, td), num(p, tr), num(p, tw), num(p, tf), num(p, per)};
  return folded(x_fn(p, fn, 6, a));
}

static void test_fold(void) {
  xpool *p = xpool_new();
  const double vals[] = {0.7, -1.3, 2.5, 0.0, -0.25, 3.0};
  int n = (int)(sizeof vals / sizeof vals[0]);
  int ok_bin = 1, ok_cmp = 1;
  for (int i = 0; i < n; i++) {
    for (int j = 0; j < n; j++) {
      double a = vals[i], b = vals[j];
      ok_bin &= same_value(foldb(p, X_ADD, a, b), a + b);
      ok_bin &= same_value(foldb(p, X_SUB, a, b), a - b);
      ok_bin &= same_value(foldb(p, X_MUL, a, b), a * b);
      ok_bin &= same_value(foldb(p, X_DIV, a, b), a / b);
      ok_bin &= same_value(foldb(p, X_POW, a, b), pow(a, b));
      ok_cmp &= foldb(p, X_LT, a, b) == (a < b ? 1.0 : 0.0);
      ok_cmp &= foldb(p, X_LE, a, b) == (a <= b ? 1.0 : 0.0);
      ok_cmp &= foldb(p, X_GT, a, b) == (a > b ? 1.0 : 0.0);
      ok_cmp &= foldb(p, X_GE, a, b) == (a >= b ? 1.0 : 0.0);
      ok_cmp &= foldb(p, X_EQ, a, b) == (a == b ? 1.0 : 0.0);
      ok_cmp &= foldb(p, X_NE, a, b) == (a != b ? 1.0 : 0.0);
      ok_cmp &= foldb(p, X_AND, a, b) == (a != 0 && b != 0 ? 1.0 : 0.0);
      ok_cmp &= foldb(p, X_OR, a, b) == (a != 0 || b != 0 ? 1.0 : 0.0);
      ok_bin &= same_value(fold2(p, FN_ATAN2, a, b), atan2(a, b));
      ok_bin &= same_value(fold2(p, FN_HYPOT, a, b), hypot(a, b));
    }
  }
  CHECK(ok_bin);
  CHECK(ok_cmp);
  CHECK(foldb(p, X_AND, 2, -3) == 1.0);
  CHECK(foldb(p, X_OR, 0, NAN) == 1.0); /* NaN is nonzero */
  CHECK(foldb(p, X_EQ, NAN, NAN) == 0.0);
  CHECK(folded(x_un(p, X_NOT, num(p, 0))) == 1.0);
  CHECK(folded(x_un(p, X_NOT, num(p, -4))) == 0.0);
  CHECK(folded(x_un(p, X_NEG, num(p, 4))) == -4.0);
  /* unary built-ins against libm */
  const double us[] = {0.3, -0.6, 0.95, 1.7, -2.2, 0.0};
  int ok_un = 1;
  for (int i = 0; i < 6; i++) {
    double a = us[i];
    ok_un &= same_value(fold1(p, FN_SIN, a), sin(a));
    ok_un &= same_value(fold1(p, FN_COS, a), cos(a));
    ok_un &= same_value(fold1(p, FN_TAN, a), tan(a));
    ok_un &= same_value(fold1(p, FN_ASIN, a), asin(a));
    ok_un &= same_value(fold1(p, FN_ACOS, a), acos(a));
    ok_un &= same_value(fold1(p, FN_ATAN, a), atan(a));
    ok_un &= same_value(fold1(p, FN_SINH, a), sinh(a));
    ok_un &= same_value(fold1(p, FN_COSH, a), cosh(a));
    ok_un &= same_value(fold1(p, FN_TANH, a), tanh(a));
    ok_un &= same_value(fold1(p, FN_EXP, a), exp(a));
    ok_un &= same_value(fold1(p, FN_LN, a), log(a));
    ok_un &= same_value(fold1(p, FN_LOG10, a), log10(a));
    ok_un &= same_value(fold1(p, FN_SQRT, a), sqrt(a));
    ok_un &= same_value(fold1(p, FN_ABS, a), fabs(a));
    ok_un &= same_value(fold1(p, FN_FLOOR, a), floor(a));
    ok_un &= same_value(fold1(p, FN_CEIL, a), ceil(a));
  }
  CHECK(ok_un);
  CHECK(fold1(p, FN_SGN, 0) == 0 && fold1(p, FN_SGN, -2) == -1 && fold1(p, FN_SGN, 1e-300) == 1);
  CHECK(fold1(p, FN_STP, 0) == 1 && fold1(p, FN_STP, -1e-300) == 0 && fold1(p, FN_STP, 5) == 1);
  /* mod: floored, the sign of y; mod(x, 0) = x */
  CHECK(fold2(p, FN_MOD, 7, 3) == 1);
  CHECK(fold2(p, FN_MOD, -7, 3) == 2);
  CHECK(fold2(p, FN_MOD, 7, -3) == -2);
  CHECK(fold2(p, FN_MOD, -7, -3) == -1);
  CHECK(fold2(p, FN_MOD, 7.5, 2) == 1.5);
  CHECK(fold2(p, FN_MOD, -0.5, 2) == 1.5);
  CHECK(fold2(p, FN_MOD, 5, 0) == 5);
  CHECK(fold2(p, FN_MOD, 6, 3) == 0 && !signbit(fold2(p, FN_MOD, 6, 3)));
  CHECK(fold2(p, FN_MOD, 6, -3) == 0 && signbit(fold2(p, FN_MOD, 6, -3)));
  CHECK_NEAR(fold2(p, FN_MOD, 10.3, 1), 0.3, 1e-14, 0);
  /* min / max with any count, if */
  CHECK(folded(FN3(p, FN_MIN, num(p, 3), num(p, 1), num(p, 2))) == 1);
  CHECK(folded(FN3(p, FN_MAX, num(p, 3), num(p, 1), num(p, 2))) == 3);
  CHECK(folded(fn_n(p, FN_MIN, 5, num(p, 3), num(p, 1), num(p, 2), num(p, -7), num(p, 0))) == -7);
  CHECK(folded(fn_n(p, FN_MAX, 5, num(p, 3), num(p, 1), num(p, 9), num(p, -7), num(p, 0))) == 9);
  CHECK(fold2(p, FN_MIN, 4, 4) == 4);
  CHECK(folded(FN3(p, FN_IF, num(p, 0.5), num(p, 1), num(p, 2))) == 1);
  CHECK(folded(FN3(p, FN_IF, num(p, 0), num(p, 1), num(p, 2))) == 2);
  /* pulse(t, td=1, tr=2, tw=3, tf=4, T) and its derivative */
  CHECK(fold_pulse(p, FN_PULSE, 0.5, 1, 2, 3, 4, 0) == 0);
  CHECK(fold_pulse(p, FN_PULSE, 1, 1, 2, 3, 4, 0) == 0);
  CHECK(fold_pulse(p, FN_PULSE, 2, 1, 2, 3, 4, 0) == 0.5);
  CHECK(fold_pulse(p, FN_PULSE, 3, 1, 2, 3, 4, 0) == 1);
  CHECK(fold_pulse(p, FN_PULSE, 5.9, 1, 2, 3, 4, 0) == 1);
  CHECK(fold_pulse(p, FN_PULSE, 6, 1, 2, 3, 4, 0) == 1);
  CHECK(fold_pulse(p, FN_PULSE, 8, 1, 2, 3, 4, 0) == 0.5);
  CHECK(fold_pulse(p, FN_PULSE, 10, 1, 2, 3, 4, 0) == 0);
  CHECK(fold_pulse(p, FN_PULSE, 22, 1, 2, 3, 4, 0) == 0);    /* T = 0: once */
  CHECK(fold_pulse(p, FN_PULSE, 22, 1, 2, 3, 4, -1) == 0);   /* T < 0: once */
  CHECK(fold_pulse(p, FN_PULSE, 22, 1, 2, 3, 4, 20) == 0.5); /* T = 20: 22 is 2 again */
  CHECK(fold_pulse(p, FN_PULSE, 28, 1, 2, 3, 4, 20) == 0.5);
  CHECK(fold_pulse(p, FN_PULSE, 0.5, 1, 2, 3, 4, 20) == 0); /* nothing before td */
  /* zero-length edges are jumps; the corner takes the right limit */
  CHECK(fold_pulse(p, FN_PULSE, 1, 1, 0, 1, 0, 0) == 1);
  CHECK(fold_pulse(p, FN_PULSE, 0.999999, 1, 0, 1, 0, 0) == 0);
  CHECK(fold_pulse(p, FN_PULSE, 1.5, 1, 0, 1, 0, 0) == 1);
  CHECK(fold_pulse(p, FN_PULSE, 2, 1, 0, 1, 0, 0) == 0);
  CHECK(fold_pulse(p, FN_DPULSE, 2, 1, 2, 3, 4, 0) == 0.5);
  CHECK(fold_pulse(p, FN_DPULSE, 4, 1, 2, 3, 4, 0) == 0);
  CHECK(fold_pulse(p, FN_DPULSE, 7, 1, 2, 3, 4, 0) == -0.25);
  CHECK(fold_pulse(p, FN_DPULSE, 11, 1, 2, 3, 4, 0) == 0);
  CHECK(fold_pulse(p, FN_DPULSE, 0, 1, 2, 3, 4, 0) == 0);
  CHECK(fold_pulse(p, FN_DPULSE, 1, 1, 0, 1, 0, 0) == 0);
  CHECK(x_pulse(8, 1, 2, 3, 4, 0) == fold_pulse(p, FN_PULSE, 8, 1, 2, 3, 4, 0));
  xpool_free(p);
}

/* ---- rnd and gauss -------------------------------------------------------------------------- */

static void test_random(void) {
  CHECK(x_rnd(0.1, 3, 0.52) == x_rnd(0.1, 3, 0.52));
  CHECK(x_rnd(0.1, 3, 0.51) == x_rnd(0.1, 3, 0.59)); /* held for dt */
  CHECK(x_rnd(0.1, 3, 0.51) != x_rnd(0.1, 3, 0.61));
  CHECK(x_rnd(0.1, 3, 0.51) != x_rnd(0.1, 4, 0.51)); /* seed matters */
  CHECK(x_gauss(0.1, 3, 0.51) == x_gauss(0.1, 3, 0.55));
  CHECK(x_gauss(0.1, 3, 0.51) != x_gauss(0.1, 3, 0.75));
  int n = 20000, in_range = 1;
  double s = 0, s2 = 0, g = 0, g2 = 0, g4 = 0;
  for (int i = 0; i < n; i++) {
    double u = x_rnd(1, 7, i + 0.5);
    in_range &= u >= 0 && u < 1;
    s += u;
    s2 += u * u;
    double z = x_gauss(0.5, 11, 0.5 * i + 0.25);
    g += z;
    g2 += z * z;
    g4 += z * z * z * z;
  }
  CHECK(in_range);
  /* moments with tolerances of about 5 standard errors */
  CHECK_NEAR(s / n, 0.5, 0.011, 0);
  CHECK_NEAR(s2 / n - (s / n) * (s / n), 1.0 / 12, 0.004, 0);
  CHECK_NEAR(g / n, 0, 0.035, 0);
  CHECK_NEAR(g2 / n, 1, 0.05, 0);
  CHECK_NEAR(g4 / n, 3, 0.35, 0);
  /* rnd inside an expression is the same function of time */
  xpool *p = xpool_new();
  xnode *r = FN2(p, FN_RND, num(p, 0.25), num(p, 5));
  double vars[1] = {0};
  CHECK(eval_at(p, r, vars, 1.3) == x_rnd(0.25, 5, 1.3));
  xnode *gs = FN2(p, FN_GAUSS, num(p, 0.25), num(p, 5));
  CHECK(eval_at(p, gs, vars, 1.3) == x_gauss(0.25, 5, 1.3));
  xpool_free(p);
}

/* ---- user functions -------------------------------------------------------------------------- */

static void test_ufn(void) {
  xpool *p = xpool_new();
  const xufn *tb = xpool_ufn(p, tab_ufn(p)); /* (-1,0) (0,2) (1,1) (1,4) (3,-2) */
  CHECK_STR(tb->name, "tb");
  CHECK(xufn_eval(tb, 0, -5) == 0);
  CHECK(xufn_eval(tb, 0, -1) == 0);
  CHECK(xufn_eval(tb, 0, -0.5) == 1);
  CHECK(xufn_eval(tb, 0, 0) == 2);
  CHECK(xufn_eval(tb, 0, 0.5) == 1.5);
  CHECK_NEAR(xufn_eval(tb, 0, 0.999999), 1.000001, 1e-12, 0);
  CHECK(xufn_eval(tb, 0, 1) == 4); /* the later ordinate holds at the jump */
  CHECK(xufn_eval(tb, 0, 2) == 1);
  CHECK(xufn_eval(tb, 0, 3) == -2);
  CHECK(xufn_eval(tb, 0, 30) == -2);
  CHECK(xufn_eval(tb, 1, -5) == 0);
  CHECK(xufn_eval(tb, 1, -1) == 2); /* at a corner: the slope on the right */
  CHECK(xufn_eval(tb, 1, -0.5) == 2);
  CHECK(xufn_eval(tb, 1, 0) == -1);
  CHECK(xufn_eval(tb, 1, 1) == -3);
  CHECK(xufn_eval(tb, 1, 2.5) == -3);
  CHECK(xufn_eval(tb, 1, 3) == 0);
  CHECK(xufn_eval(tb, 2, 0.5) == 0);

  const xufn *ln = xpool_ufn(p, lin_ufn(p)); /* 1 + 2x on [-1, 2], SL 0.5, SU -1 */
  CHECK(xufn_eval(ln, 0, 0) == 1);
  CHECK(xufn_eval(ln, 0, -1) == -1);
  CHECK(xufn_eval(ln, 0, -3) == -2);
  CHECK(xufn_eval(ln, 0, 2) == 5);
  CHECK(xufn_eval(ln, 0, 4) == 3);
  CHECK(xufn_eval(ln, 1, -3) == 0.5);
  CHECK(xufn_eval(ln, 1, -1) == 2);
  CHECK(xufn_eval(ln, 1, 0) == 2);
  CHECK(xufn_eval(ln, 1, 2) == -1);
  CHECK(xufn_eval(ln, 1, 3) == -1);
  CHECK(xufn_eval(ln, 2, 3) == 0);
  xufn sat = {.name = "dryf", .kind = UFN_LIN, .a = 0, .b = 5, .l = -0.4, .u = 0.4, .sl = 0, .su = 0};
  CHECK(xufn_eval(&sat, 0, 1) == 2 && xufn_eval(&sat, 0, -1) == -2);
  CHECK(xufn_eval(&sat, 0, 0.1) == 0.5);
  xufn unb = {.name = "u", .kind = UFN_LIN, .a = 1, .b = 3, .l = -INFINITY, .u = INFINITY, .sl = 3, .su = 3};
  CHECK(xufn_eval(&unb, 0, -1e6) == 1 - 3e6 && xufn_eval(&unb, 0, 2) == 7);
  CHECK(xufn_eval(&unb, 1, -1e300) == 3 && xufn_eval(&unb, 1, 1e300) == 3);

  const xufn *pl = xpool_ufn(p, pol_ufn(p)); /* 1 - 2x + 3x^2 + 0.5x^3 */
  CHECK(xufn_eval(pl, 0, 2) == 1 - 4 + 12 + 4);
  CHECK(xufn_eval(pl, 1, 2) == -2 + 12 + 6);
  CHECK(xufn_eval(pl, 2, 2) == 6 + 6);
  CHECK(xufn_eval(pl, 3, 2) == 3);
  CHECK(xufn_eval(pl, 4, 2) == 0);
  CHECK(xufn_eval(pl, 0, 0) == 1);

  /* the pool copies what it is given */
  double xs[] = {0, 1}, ys[] = {0, 10};
  xufn f = {.name = "tmp", .kind = UFN_TAB, .n = 2, .x = xs, .y = ys};
  char name[] = "tmp";
  f.name = name;
  const xufn *g = xpool_ufn(p, xpool_add_ufn(p, &f));
  ys[1] = -1;
  name[0] = 'X';
  CHECK(xufn_eval(g, 0, 0.5) == 5);
  CHECK_STR(g->name, "tmp");
  CHECK(xpool_ufn(p, 99) == NULL);
  xpool_free(p);
}

/* ---- printing ------------------------------------------------------------------------------- */

static void test_print(void) {
  xpool *p = xpool_new();
  xnode *x = x_var(p, 0), *y = x_var(p, 1), *z = x_var(p, 2);
  xnode *a = x_var(p, 3), *b = x_var(p, 4), *c = x_var(p, 5), *t = x_time(p);
  CHECK_PRINT(p, x_neg(p, pw(p, x, num(p, 2))), "-x^2");
  CHECK_PRINT(p, pw(p, x_neg(p, x), num(p, 2)), "(-x)^2");
  CHECK_PRINT(p, pw(p, a, pw(p, b, c)), "a^b^c");
  CHECK_PRINT(p, pw(p, pw(p, a, b), c), "(a^b)^c");
  CHECK_PRINT(p, pw(p, num(p, 2), pw(p, num(p, 3), x)), "2^3^x");
  CHECK_PRINT(p, pw(p, num(p, 2), pw(p, num(p, 3), num(p, 2))), "512"); /* 2^9 */
  CHECK_PRINT(p, x_mul(p, x_add(p, a, b), c), "(a+b)*c");
  CHECK_PRINT(p, x_add(p, x_mul(p, a, b), c), "a*b+c");
  CHECK_PRINT(p, x_mul(p, a, x_add(p, b, c)), "a*(b+c)");
  CHECK_PRINT(p, x_sub(p, a, x_sub(p, b, c)), "a-(b-c)");
  CHECK_PRINT(p, x_sub(p, x_sub(p, a, b), c), "a-b-c");
  CHECK_PRINT(p, x_add(p, a, x_add(p, b, c)), "a+(b+c)");
  CHECK_PRINT(p, x_sub(p, a, x_add(p, b, c)), "a-(b+c)");
  CHECK_PRINT(p, x_div(p, a, x_mul(p, b, c)), "a/(b*c)");
  CHECK_PRINT(p, x_mul(p, x_div(p, a, b), c), "a/b*c");
  CHECK_PRINT(p, x_div(p, x_mul(p, a, b), c), "a*b/c");
  CHECK_PRINT(p, x_div(p, a, x_div(p, b, c)), "a/(b/c)");
  CHECK_PRINT(p, x_neg(p, x_add(p, a, b)), "-(a+b)");
  CHECK_PRINT(p, x_neg(p, x_mul(p, a, b)), "-(a*b)");
  CHECK_PRINT(p, x_mul(p, x_neg(p, a), b), "-a*b");
  CHECK_PRINT(p, x_mul(p, a, x_neg(p, b)), "a*(-b)");
  CHECK_PRINT(p, x_mul(p, num(p, -2), x), "-2*x");
  CHECK_PRINT(p, x_sub(p, a, x_mul(p, num(p, -2), x)), "a-(-2*x)");
  CHECK_PRINT(p, pw(p, x, num(p, -1)), "x^(-1)");
  CHECK_PRINT(p, pw(p, num(p, -2), x), "(-2)^x");
  CHECK_PRINT(p, pw(p, x, x_neg(p, y)), "x^(-y)");
  CHECK_PRINT(p, x_un(p, X_NOT, x_bin(p, X_LT, a, b)), "!(a<b)");
  CHECK_PRINT(p, x_un(p, X_NOT, a), "!a");
  CHECK_PRINT(p, x_neg(p, x_un(p, X_NOT, a)), "-!a");
  CHECK_PRINT(p, x_bin(p, X_OR, x_bin(p, X_LT, a, b), x_bin(p, X_AND, c, x)), "a<b|c&x");
  CHECK_PRINT(p, x_bin(p, X_AND, x_bin(p, X_OR, a, b), c), "(a|b)&c");
  CHECK_PRINT(p, x_bin(p, X_LT, x_bin(p, X_LT, a, b), c), "(a<b)<c");
  CHECK_PRINT(p, x_bin(p, X_LT, a, x_bin(p, X_LT, b, c)), "a<(b<c)");
  CHECK_PRINT(p, x_bin(p, X_LE, x_add(p, a, b), c), "a+b<=c");
  CHECK_PRINT(p, x_bin(p, X_GT, a, b), "a>b");
  CHECK_PRINT(p, x_bin(p, X_GE, a, b), "a>=b");
  CHECK_PRINT(p, x_bin(p, X_EQ, a, b), "a==b");
  CHECK_PRINT(p, x_bin(p, X_NE, a, b), "a!=b");
  CHECK_PRINT(p, x_mul(p, x_bin(p, X_LT, t, num(p, 0.5)), t), "(time<0.5)*time");
  CHECK_PRINT(p, x_mul(p, num(p, 0.1), FN1(p, FN_COS, x_mul(p, num(p, 5), t))), "0.1*cos(5*time)");
  CHECK_PRINT(p, FN2(p, FN_ATAN2, y, x), "atan2(y, x)");
  CHECK_PRINT(p, FN3(p, FN_MIN, a, b, c), "min(a, b, c)");
  CHECK_PRINT(p, FN3(p, FN_IF, x_bin(p, X_GT, x, num(p, 0)), a, b), "if(x>0, a, b)");
  CHECK_PRINT(p, FN1(p, FN_LN, x), "ln(x)");
  CHECK_PRINT(p, FN1(p, FN_LOG10, x), "log10(x)");
  CHECK_PRINT(p, pw(p, FN1(p, FN_SIN, x), num(p, 2)), "sin(x)^2");
  xnode *pa[6] = {t, num(p, 1), num(p, 1e-3), num(p, 2.5), num(p, 1e20), num(p, 0)};
  CHECK_PRINT(p, x_fn(p, FN_PULSE, 6, pa), "pulse(time, 1, 0.001, 2.5, 1e+20, 0)");
  CHECK_PRINT(p, x_fn(p, FN_DPULSE, 6, pa), "dpulse(time, 1, 0.001, 2.5, 1e+20, 0)");
  int pl = pol_ufn(p);
  CHECK_PRINT(p, x_ufn(p, pl, 0, x_add(p, x, y)), "pl(x+y)");
  CHECK_PRINT(p, x_ufn(p, pl, 1, x), "pl'(x)");
  CHECK_PRINT(p, x_ufn(p, pl, 2, x), "pl''(x)");
  CHECK_PRINT(p, x_add(p, num(p, 0.1), num(p, 0.2)), "0.30000000000000004");
  CHECK_PRINT(p, x_mul(p, num(p, 1.0 / 3), z), "0.3333333333333333*z");
  strbuf sb = {0};
  x_print(p, x_add(p, x_var(p, 7), x_var(p, 12)), &sb, NULL, NULL);
  CHECK_STR(sb_str(&sb), "x7+x12");
  sb_free(&sb);
  xpool_free(p);
}

/* ---- derivatives against finite differences --------------------------------------------------- */

typedef xnode *(*builder)(xpool *p, xnode **v);

typedef struct dcase {
  const char *name;
  builder build;
  double lo[3], hi[3]; /* domain of x0, x1, x2 */
  int nvars;
  int min_checked; /* of 200 points; the rest may be skipped near non-smooth places */
} dcase;

static int g_tab, g_lin, g_pol; /* user function indices in the derivative test's pool */

#define U(v) x_mul(p, v[0], v[1]) /* a two-variable argument, to exercise the chain rule */
static xnode *b_neg(xpool *p, xnode **v) { return x_neg(p, U(v)); }
static xnode *b_add(xpool *p, xnode **v) { return x_add(p, v[0], x_mul(p, v[1], v[1])); }
static xnode *b_sub(xpool *p, xnode **v) { return x_sub(p, v[0], x_mul(p, v[1], v[0])); }
static xnode *b_mul(xpool *p, xnode **v) { return x_mul(p, x_add(p, v[0], v[1]), v[1]); }
static xnode *b_div(xpool *p, xnode **v) { return x_div(p, v[0], v[1]); }
static xnode *b_pow_var(xpool *p, xnode **v) { return pw(p, v[0], v[1]); }
static xnode *b_pow_int(xpool *p, xnode **v) { return pw(p, U(v), num(p, 3)); }
static xnode *b_pow_neg(xpool *p, xnode **v) { return pw(p, U(v), num(p, -2)); }
static xnode *b_pow_half(xpool *p, xnode **v) { return pw(p, U(v), num(p, 2.5)); }
static xnode *b_pow_base(xpool *p, xnode **v) { return pw(p, num(p, 2), U(v)); }
static xnode *b_pow_expr(xpool *p, xnode **v) { return pw(p, v[0], x_mul(p, v[1], v[2])); }
static xnode *b_not(xpool *p, xnode **v) { return x_un(p, X_NOT, x_sub(p, v[0], v[1])); }
static xnode *b_lt(xpool *p, xnode **v) { return x_bin(p, X_LT, v[0], v[1]); }
static xnode *b_le(xpool *p, xnode **v) { return x_bin(p, X_LE, v[0], v[1]); }
static xnode *b_gt(xpool *p, xnode **v) { return x_bin(p, X_GT, v[0], v[1]); }
static xnode *b_ge(xpool *p, xnode **v) { return x_bin(p, X_GE, v[0], v[1]); }
static xnode *b_eq(xpool *p, xnode **v) { return x_bin(p, X_EQ, v[0], v[1]); }
static xnode *b_ne(xpool *p, xnode **v) { return x_bin(p, X_NE, v[0], v[1]); }
static xnode *b_and(xpool *p, xnode **v) { return x_bin(p, X_AND, v[0], v[1]); }
static xnode *b_or(xpool *p, xnode **v) { return x_bin(p, X_OR, v[0], v[1]); }
static xnode *b_cmp_mix(xpool *p, xnode **v) { /* a relational waveform as in the listings */
  return x_mul(p, v[0], x_bin(p, X_GT, v[1], num(p, 0.5)));
}
#define UNARY(nm, f) \
  static xnode *b_##nm(xpool *p, xnode **v) { return FN1(p, f, U(v)); }
UNARY(sin, FN_SIN)
UNARY(cos, FN_COS)
UNARY(tan, FN_TAN)
UNARY(asin, FN_ASIN)
UNARY(acos, FN_ACOS)
UNARY(atan, FN_ATAN)
UNARY(sinh, FN_SINH)
UNARY(cosh, FN_COSH)
UNARY(tanh, FN_TANH)
UNARY(exp, FN_EXP)
UNARY(ln, FN_LN)
UNARY(log10, FN_LOG10)
UNARY(sqrt, FN_SQRT)
UNARY(abs, FN_ABS)
UNARY(sgn, FN_SGN)
UNARY(floor, FN_FLOOR)
UNARY(ceil, FN_CEIL)
UNARY(stp, FN_STP)
static xnode *b_atan2(xpool *p, xnode **v) { return FN2(p, FN_ATAN2, v[0], v[1]); }
static xnode *b_hypot(xpool *p, xnode **v) { return FN2(p, FN_HYPOT, v[0], v[1]); }
static xnode *b_mod(xpool *p, xnode **v) { return FN2(p, FN_MOD, v[0], v[1]); }
static xnode *b_min2(xpool *p, xnode **v) { return FN2(p, FN_MIN, v[0], v[1]); }
static xnode *b_min3(xpool *p, xnode **v) {
  return FN3(p, FN_MIN, x_mul(p, v[0], v[1]), v[1], x_add(p, v[2], v[0]));
}
static xnode *b_max2(xpool *p, xnode **v) { return FN2(p, FN_MAX, v[0], v[1]); }
static xnode *b_max3(xpool *p, xnode **v) {
  return FN3(p, FN_MAX, x_mul(p, v[0], v[1]), v[1], x_add(p, v[2], v[0]));
}
static xnode *b_max5(xpool *p, xnode **v) {
  return fn_n(p, FN_MAX, 5, v[0], v[1], v[2], x_mul(p, v[0], v[2]), FN1(p, FN_SIN, v[1]));
}
static xnode *b_if(xpool *p, xnode **v) {
  return FN3(p, FN_IF, x_bin(p, X_GT, v[0], v[1]), x_mul(p, v[0], v[2]), FN1(p, FN_SIN, v[1]));
}
static xnode *b_pulse(xpool *p, xnode **v) {
  return fn_n(p, FN_PULSE, 6, v[0], v[1], num(p, 2), num(p, 3), num(p, 4), num(p, 10));
}
static xnode *b_pulse_rise(xpool *p, xnode **v) {
  return fn_n(p, FN_PULSE, 6, x_mul(p, v[0], v[2]), v[1], num(p, 2), num(p, 3), num(p, 4), num(p, 0));
}
static xnode *b_pulse_fall(xpool *p, xnode **v) {
  return fn_n(p, FN_PULSE, 6, v[0], v[1], num(p, 2), num(p, 3), num(p, 4), num(p, 0));
}
static xnode *b_dpulse(xpool *p, xnode **v) {
  return fn_n(p, FN_DPULSE, 6, v[0], v[1], num(p, 2), num(p, 3), num(p, 4), num(p, 10));
}
static xnode *b_tab(xpool *p, xnode **v) { return x_ufn(p, g_tab, 0, U(v)); }
static xnode *b_tab1(xpool *p, xnode **v) { return x_ufn(p, g_tab, 1, U(v)); }
static xnode *b_lin(xpool *p, xnode **v) { return x_ufn(p, g_lin, 0, U(v)); }
static xnode *b_lin1(xpool *p, xnode **v) { return x_ufn(p, g_lin, 1, U(v)); }
static xnode *b_pol(xpool *p, xnode **v) { return x_ufn(p, g_pol, 0, U(v)); }
static xnode *b_pol1(xpool *p, xnode **v) { return x_ufn(p, g_pol, 1, U(v)); }
static xnode *b_pol2(xpool *p, xnode **v) { return x_ufn(p, g_pol, 2, U(v)); }
static xnode *b_composite(xpool *p, xnode **v) {
  xnode *s = FN1(p, FN_SIN, v[0]);
  xnode *q = x_div(p, x_mul(p, s, FN1(p, FN_EXP, v[1])), x_add(p, num(p, 1), pw(p, v[2], num(p, 2))));
  return x_sub(p, q, x_mul(p, s, FN1(p, FN_SQRT, FN2(p, FN_HYPOT, v[1], v[2]))));
}
static xnode *b_deep(xpool *p, xnode **v) { /* a DAG with heavy sharing: 2^40 paths */
  xnode *e = x_add(p, v[0], x_mul(p, num(p, 0.1), v[1]));
  for (int i = 0; i < 40; i++) e = x_mul(p, num(p, 0.5), x_add(p, FN1(p, FN_SIN, e), e));
  return e;
}

#define ALL3 \
  {-3, -3, -3}, { 3, 3, 3 }
static const dcase dcases[] = {
    {"neg", b_neg, ALL3, 2, 200},
    {"add", b_add, ALL3, 2, 200},
    {"sub", b_sub, ALL3, 2, 200},
    {"mul", b_mul, ALL3, 2, 200},
    {"div", b_div, {-3, 0.3, 0}, {3, 3, 0}, 2, 200},
    {"div-neg", b_div, {-3, -3, 0}, {3, -0.3, 0}, 2, 200},
    {"pow x^y", b_pow_var, {0.2, -2, 0}, {3, 2, 0}, 2, 200},
    {"pow u^3", b_pow_int, ALL3, 2, 200},
    {"pow u^-2", b_pow_neg, {0.3, 0.3, 0}, {2, 2, 0}, 2, 200},
    {"pow u^2.5", b_pow_half, {0.1, 0.1, 0}, {2, 2, 0}, 2, 200},
    {"pow 2^u", b_pow_base, ALL3, 2, 200},
    {"pow x^(y*z)", b_pow_expr, {0.2, -1, -1}, {3, 1, 1}, 3, 200},
    {"not", b_not, ALL3, 2, 190},
    {"lt", b_lt, ALL3, 2, 190},
    {"le", b_le, ALL3, 2, 190},
    {"gt", b_gt, ALL3, 2, 190},
    {"ge", b_ge, ALL3, 2, 190},
    {"eq", b_eq, ALL3, 2, 190},
    {"ne", b_ne, ALL3, 2, 190},
    {"and", b_and, ALL3, 2, 190},
    {"or", b_or, ALL3, 2, 190},
    {"cmp*x", b_cmp_mix, {-3, 0, 0}, {3, 1, 0}, 2, 190},
    {"sin", b_sin, ALL3, 2, 200},
    {"cos", b_cos, ALL3, 2, 200},
    {"tan", b_tan, {-1.1, -1.1, 0}, {1.1, 1.1, 0}, 2, 200},
    {"asin", b_asin, {-0.9, -0.9, 0}, {0.9, 0.9, 0}, 2, 200},
    {"acos", b_acos, {-0.9, -0.9, 0}, {0.9, 0.9, 0}, 2, 200},
    {"atan", b_atan, ALL3, 2, 200},
    {"atan2", b_atan2, {-3, 0.2, 0}, {3, 3, 0}, 2, 200},
    {"atan2 left", b_atan2, {0.2, -3, 0}, {3, 3, 0}, 2, 200},
    {"sinh", b_sinh, {-2, -2, 0}, {2, 2, 0}, 2, 200},
    {"cosh", b_cosh, {-2, -2, 0}, {2, 2, 0}, 2, 200},
    {"tanh", b_tanh, {-2, -2, 0}, {2, 2, 0}, 2, 200},
    {"exp", b_exp, {-2, -2, 0}, {2, 2, 0}, 2, 200},
    {"ln", b_ln, {0.1, 0.1, 0}, {3, 3, 0}, 2, 200},
    {"log10", b_log10, {0.1, 0.1, 0}, {3, 3, 0}, 2, 200},
    {"sqrt", b_sqrt, {0.1, 0.1, 0}, {3, 3, 0}, 2, 200},
    {"abs", b_abs, ALL3, 2, 190},
    {"sgn", b_sgn, ALL3, 2, 190},
    {"floor", b_floor, ALL3, 2, 190},
    {"ceil", b_ceil, ALL3, 2, 190},
    {"stp", b_stp, ALL3, 2, 190},
    {"hypot", b_hypot, ALL3, 2, 200},
    {"mod", b_mod, {-5, 0.5, 0}, {5, 2, 0}, 2, 190},
    {"mod neg y", b_mod, {-5, -2, 0}, {5, -0.5, 0}, 2, 190},
    {"min2", b_min2, ALL3, 2, 190},
    {"min3", b_min3, ALL3, 3, 190},
    {"max2", b_max2, ALL3, 2, 190},
    {"max3", b_max3, ALL3, 3, 190},
    {"max5", b_max5, ALL3, 3, 190},
    {"if", b_if, ALL3, 3, 190},
    {"pulse", b_pulse, {0, 0, 0}, {25, 2, 0}, 2, 190},
    {"pulse rising edge", b_pulse_rise, {1, 0, 0.9}, {1.8, 0.8, 1.1}, 3, 200},
    {"pulse falling edge", b_pulse_fall, {6.2, 0, 0}, {8.8, 0.1, 0}, 2, 200},
    {"dpulse", b_dpulse, {0, 0, 0}, {25, 2, 0}, 2, 190},
    {"tab", b_tab, {-2, -2, 0}, {2, 2, 0}, 2, 190},
    {"tab'", b_tab1, {-2, -2, 0}, {2, 2, 0}, 2, 190},
    {"lin", b_lin, {-2, -2, 0}, {2, 2, 0}, 2, 190},
    {"lin'", b_lin1, {-2, -2, 0}, {2, 2, 0}, 2, 190},
    {"pol", b_pol, ALL3, 2, 200},
    {"pol'", b_pol1, ALL3, 2, 200},
    {"pol''", b_pol2, ALL3, 2, 200},
    {"composite", b_composite, ALL3, 3, 200},
    {"deep shared DAG", b_deep, {-1, -1, 0}, {1, 1, 0}, 2, 200},
};

/* Checks d e/d x_k at 200 points of the case's box against a central difference with step
 * h = 1e-6*max(1,|x_k|). A point where the one-sided differences disagree (a kink or a jump
 * within h) is skipped; the case states how many points must remain. */
static void check_dcase(xpool *p, const dcase *dc, rng *r) {
  xnode *v[3] = {x_var(p, 0), x_var(p, 1), x_var(p, 2)};
  xnode *e = dc->build(p, v);
  for (int k = 0; k < dc->nvars; k++) {
    xnode *de = x_diff(p, e, k);
    int checked = 0, failed = 0;
    for (int i = 0; i < 200; i++) {
      double x[3];
      for (int j = 0; j < 3; j++) x[j] = rng_range(r, dc->lo[j], dc->hi[j]);
      double h = 1e-6 * fmax(1, fabs(x[k])), xk = x[k];
      double f0 = eval_at(p, e, x, 0);
      x[k] = xk + h;
      double fp = eval_at(p, e, x, 0);
      x[k] = xk - h;
      double fm = eval_at(p, e, x, 0);
      x[k] = xk;
      double fl = (f0 - fm) / h, fr = (fp - f0) / h;
      if (fabs(fl - fr) > 1e-4 * (1 + fabs(fl) + fabs(fr))) continue;
      double fd = (fp - fm) / (2 * h), an = eval_at(p, de, x, 0);
      checked++;
      if (!(fabs(an - fd) <= 1e-6 * (1 + fabs(f0)) + 1e-6 * fabs(fd))) {
        if (!failed++)
          fprintf(stderr, "derivative of %s wrt x%d at (%g, %g, %g): %.17g, difference %.17g\n", dc->name, k,
                  x[0], x[1], x[2], an, fd);
      }
    }
    CHECK(failed == 0);
    if (checked < dc->min_checked)
      fprintf(stderr, "derivative of %s wrt x%d: only %d points checked\n", dc->name, k, checked);
    CHECK(checked >= dc->min_checked);
  }
}

static int tree_size(const xnode *e) {
  int n = 1;
  for (int i = 0; i < e->nargs; i++) n += tree_size(e->args[i]);
  return n;
}

static void test_diff(void) {
  xpool *p = xpool_new();
  g_tab = tab_ufn(p);
  g_lin = lin_ufn(p);
  g_pol = pol_ufn(p);
  rng r = {12345};
  for (size_t i = 0; i < sizeof dcases / sizeof dcases[0]; i++) check_dcase(p, &dcases[i], &r);

  /* exact forms */
  xnode *x = x_var(p, 0), *y = x_var(p, 1), *t = x_time(p), *zero = num(p, 0), *one = num(p, 1);
  CHECK(x_diff(p, x, 0) == one);
  CHECK(x_diff(p, x, 1) == zero);
  CHECK(x_diff(p, t, 0) == zero);
  CHECK_PRINT(p, x_diff(p, pw(p, x, num(p, 3)), 0), "3*x^2");
  CHECK_PRINT(p, x_diff(p, pw(p, x, num(p, 2)), 0), "2*x");
  CHECK_PRINT(p, x_diff(p, x_mul(p, x, y), 0), "y");
  CHECK_PRINT(p, x_diff(p, FN1(p, FN_SIN, x), 0), "cos(x)");
  CHECK_PRINT(p, x_diff(p, FN1(p, FN_ABS, x), 0), "sgn(x)");
  CHECK_PRINT(p, x_diff(p, FN2(p, FN_MIN, x, y), 0), "if(x<=y, 1, 0)");
  CHECK_PRINT(p, x_diff(p, x_ufn(p, g_pol, 0, x), 0), "pl'(x)");
  CHECK(x_diff(p, FN1(p, FN_SIN, y), 0) == zero);
  xnode *indep = FN1(p, FN_SIN, x_mul(p, y, y));
  int before = xpool_count(p);
  CHECK(x_diff(p, indep, 0) == zero);
  CHECK(xpool_count(p) == before); /* an independent subexpression leaves no garbage */
  CHECK(x_diff(p, FN2(p, FN_DELAY, x, num(p, 1)), 0) == zero);
  CHECK(x_diff(p, FN2(p, FN_RND, x, y), 0) == zero);
  CHECK(x_diff(p, FN2(p, FN_GAUSS, x, y), 0) == zero);
  CHECK(x_diff(p, x_bin(p, X_LT, x, y), 0) == zero);
  /* pulse: only t and td move it; the shape arguments count as constants */
  xnode *pa[6] = {t, num(p, 1), x, num(p, 3), num(p, 4), num(p, 0)};
  CHECK(x_diff(p, x_fn(p, FN_PULSE, 6, pa), 0) == zero);
  /* the shared DAG's derivative stays small (memoised, linear) */
  xnode *v[3] = {x, y, x_var(p, 2)};
  xnode *deep = b_deep(p, v);
  before = xpool_count(p);
  x_diff(p, deep, 0);
  CHECK(xpool_count(p) - before < 40 * 12);
  xpool_free(p);
}

/* ---- time derivatives ---------------------------------------------------------------------- */

typedef struct hist {
  xpool *p;
  const double *vars;
} hist;

/* A history in which variables keep their current values: the past of x is x at t_past. */
static double past_value(void *user, const xnode *x, double t_past) {
  hist *h = user;
  return eval_at(h->p, (xnode *)x, h->vars, t_past);
}

typedef struct denv {
  xpool *p;
} denv;

/* Variables 0..4 have derivatives 10..14; 5 and 6 are definitions; 8 and 9 define each other;
 * everything else has no derivative. */
static int env_dvar(void *user, int var) {
  (void)user;
  return var >= 0 && var < 5 ? var + 10 : -1;
}
static xnode *env_defbody(void *user, int var) {
  xpool *p = ((denv *)user)->p;
  switch (var) {
    case 5:
      return x_add(p, x_mul(p, x_var(p, 0), x_var(p, 0)), x_var(p, 6));
    case 6:
      return x_mul(p, FN1(p, FN_SIN, x_time(p)), x_var(p, 1));
    case 8:
      return x_add(p, x_var(p, 9), num(p, 1));
    case 9:
      return x_mul(p, x_var(p, 8), num(p, 2));
    default:
      return NULL;
  }
}

static void test_time_derivatives(void) {
  xpool *p = xpool_new();
  xnode *t = x_time(p), *x = x_var(p, 0), *y = x_var(p, 1), *zero = num(p, 0);
  denv de = {p};
  xenv env = {&de, env_dvar, env_defbody};
  rng r = {777};

  /* %yC with yC = 0.1*cos(5*time) is -0.5*sin(5*time) */
  xnode *yc = x_mul(p, num(p, 0.1), FN1(p, FN_COS, x_mul(p, num(p, 5), t)));
  int bad = -1;
  xnode *dyc = x_ddt(p, yc, &env, &bad);
  CHECK(dyc != NULL && bad == -1);
  CHECK_PRINT(p, dyc, "-0.5*sin(5*time)");
  CHECK(dyc == x_diff_time(p, yc));
  double vars[16] = {0};
  for (int i = 0; i < 20; i++) {
    double tt = rng_range(&r, 0, 10);
    CHECK_NEAR(eval_at(p, dyc, vars, tt), -0.5 * sin(5 * tt), 1e-15, 1e-14);
  }

  /* explicit partial: variables held fixed */
  xnode *e = x_mul(p, FN1(p, FN_SIN, x_mul(p, num(p, 3), t)), x);
  xnode *dt = x_diff_time(p, e);
  CHECK_PRINT(p, dt, "3*cos(3*time)*x");
  CHECK(x_diff_time(p, x) == zero);
  CHECK(x_diff_time(p, x_mul(p, x, y)) == zero);
  CHECK(x_diff_time(p, FN2(p, FN_RND, num(p, 0.1), num(p, 1))) == zero);
  CHECK(x_diff_time(p, FN2(p, FN_GAUSS, num(p, 0.1), num(p, 1))) == zero);
  CHECK(x_diff_time(p, FN2(p, FN_DELAY, x, num(p, 1))) == zero);
  /* time partial against a difference in time, for an expression mixing time and variables */
  xnode *mix = x_add(p, pw(p, t, x), x_div(p, FN1(p, FN_ATAN, x_mul(p, t, y)), x_add(p, t, num(p, 1))));
  xnode *dmix = x_diff_time(p, mix);
  int ok = 1;
  for (int i = 0; i < 100; i++) {
    double v2[2] = {rng_range(&r, -2, 2), rng_range(&r, -2, 2)}, tt = rng_range(&r, 0.5, 5);
    double h = 1e-6 * tt;
    double fd = (eval_at(p, mix, v2, tt + h) - eval_at(p, mix, v2, tt - h)) / (2 * h);
    double an = eval_at(p, dmix, v2, tt);
    ok &= fabs(an - fd) <= 1e-6 * (1 + fabs(eval_at(p, mix, v2, tt)));
  }
  CHECK(ok);

  /* delay of a function of time: the time partial is the delayed derivative */
  xnode *dl = FN2(p, FN_DELAY, FN1(p, FN_SIN, x_mul(p, num(p, 2), t)), num(p, 0.5));
  xnode *ddl = x_diff_time(p, dl);
  CHECK_PRINT(p, ddl, "delay(2*cos(2*time), 0.5)");
  hist hs = {p, vars};
  xeval ev = {vars, 3.0, past_value, &hs};
  CHECK_NEAR(x_eval(p, ddl, &ev), 2 * cos(2 * 2.5), 1e-15, 1e-14);
  ev.delay = NULL; /* no history: delay gives the current value */
  CHECK_NEAR(x_eval(p, ddl, &ev), 2 * cos(2 * 3.0), 1e-15, 1e-14);

  /* total derivative with a chain of definitions: v5 = x0^2 + v6, v6 = sin(time)*x1 */
  xnode *z = x_var(p, 2);
  xnode *g = x_mul(p, x_var(p, 5), z);
  xnode *dg = x_ddt(p, g, &env, &bad);
  CHECK(dg != NULL);
  ok = 1;
  for (int i = 0; i < 100; i++) {
    double w[16];
    for (int j = 0; j < 16; j++) w[j] = rng_range(&r, -2, 2);
    double tt = rng_range(&r, 0, 10);
    /* v5 keeps its own value; only its derivative comes from the definition */
    double dbody = 2 * w[0] * w[10] + cos(tt) * w[1] + sin(tt) * w[11];
    double want = dbody * w[2] + w[5] * w[12];
    ok &= fabs(eval_at(p, dg, w, tt) - want) <= 1e-12 * (1 + fabs(want));
  }
  CHECK(ok);

  /* without definitions, x_ddt = x_diff_time + sum over vars of x_diff * dvar */
  xnode *q = x_add(p, x_mul(p, FN1(p, FN_SIN, x_mul(p, x, t)), FN1(p, FN_EXP, y)),
                   FN2(p, FN_HYPOT, x, x_sub(p, y, t)));
  xnode *dq = x_ddt(p, q, &env, &bad);
  xnode *sum = x_diff_time(p, q);
  for (int v = 0; v < 2; v++) sum = x_add(p, sum, x_mul(p, x_diff(p, q, v), x_var(p, v + 10)));
  ok = dq != NULL;
  for (int i = 0; i < 100 && dq; i++) {
    double w[16];
    for (int j = 0; j < 16; j++) w[j] = rng_range(&r, -2, 2);
    double tt = rng_range(&r, 0, 3), a = eval_at(p, dq, w, tt), b = eval_at(p, sum, w, tt);
    ok &= fabs(a - b) <= 1e-12 * (1 + fabs(b));
  }
  CHECK(ok);

  /* delay inside a total derivative: delay(ddt(x), tau), and (1 - dtau/dt) when tau moves */
  xnode *dd = x_ddt(p, FN2(p, FN_DELAY, x_mul(p, x, t), num(p, 0.3)), &env, &bad);
  CHECK_PRINT(p, dd, "delay(v10*time+x, 0.3)"); /* d(x*time) = dx*time + x */
  CHECK_PRINT(p, x_ddt(p, FN2(p, FN_DELAY, x, y), &env, &bad), "delay(v10, y)*(1-v11)");

  /* a variable without derivative */
  bad = -1;
  CHECK(x_ddt(p, x_add(p, x, x_var(p, 7)), &env, &bad) == NULL);
  CHECK(bad == 7);
  bad = -1;
  CHECK(x_ddt(p, x_mul(p, FN1(p, FN_SIN, x_var(p, 6)), x_var(p, 20)), &env, &bad) == NULL);
  CHECK(bad == 20);
  /* circular definitions are reported instead of recursing forever */
  bad = -1;
  CHECK(x_ddt(p, x_var(p, 8), &env, &bad) == NULL);
  CHECK(bad == 8 || bad == 9);
  /* no defbody callback at all, and no dvar callback at all */
  xenv env2 = {&de, env_dvar, NULL};
  CHECK(x_ddt(p, x_var(p, 5), &env2, &bad) == NULL && bad == 5);
  xenv env3 = {&de, NULL, NULL};
  CHECK(x_ddt(p, t, &env3, &bad) == num(p, 1));
  CHECK(x_ddt(p, x, &env3, &bad) == NULL && bad == 0);
  xpool_free(p);
}

/* ---- predicates ------------------------------------------------------------------------------- */

static void collect_var(void *user, int var) {
  VEC(int) *seen = user;
  vec_push(*seen, var);
}

static void test_predicates(void) {
  xpool *p = xpool_new();
  xnode *x = x_var(p, 3), *y = x_var(p, 1), *t = x_time(p);
  CHECK(x_is_num(num(p, 2), 2) && !x_is_num(num(p, 2), 3) && !x_is_num(x, 0));
  CHECK(x_is_const(num(p, 2)));
  CHECK(x_is_const(x_div(p, num(p, 0), num(p, 0))));
  CHECK(!x_is_const(x));
  CHECK(!x_is_const(t));
  CHECK(!x_is_const(x_add(p, num(p, 1), FN1(p, FN_SIN, x))));
  CHECK(!x_is_const(FN2(p, FN_DELAY, num(p, 1), num(p, 1))));
  CHECK(!x_is_const(FN2(p, FN_RND, num(p, 1), num(p, 1))));
  CHECK(x_reads_time(x_add(p, x, FN1(p, FN_COS, t))));
  CHECK(x_reads_time(x_mul(p, x, FN2(p, FN_GAUSS, num(p, 1), num(p, 2)))));
  CHECK(x_reads_time(FN2(p, FN_RND, num(p, 1), num(p, 2))));
  CHECK(!x_reads_time(x_mul(p, x, y)));
  CHECK(!x_reads_time(num(p, 4)));
  xnode *e = x_add(p, x_mul(p, x, y), FN3(p, FN_IF, x_var(p, 7), x, x_mul(p, y, t)));
  VEC(int) seen = {0};
  x_foreach_var(p, e, collect_var, &seen);
  CHECK(seen.n == 3);
  CHECK(seen.n == 3 && seen.v[0] == 3 && seen.v[1] == 1 && seen.v[2] == 7);
  vec_free(seen);
  x_foreach_var(p, num(p, 1), collect_var, &seen);
  CHECK(seen.n == 0);
  vec_free(seen);

  CHECK(xfn_lookup("sin") == FN_SIN);
  CHECK(xfn_lookup("SIN") == FN_SIN);
  CHECK(xfn_lookup("log") == FN_LN && xfn_lookup("Ln") == FN_LN);
  CHECK(xfn_lookup("log10") == FN_LOG10);
  CHECK(xfn_lookup("Pulse") == FN_PULSE);
  CHECK(xfn_lookup("gauss") == FN_GAUSS);
  CHECK(xfn_lookup("dpulse") == -1);
  CHECK(xfn_lookup("foo") == -1);
  CHECK(xfn_table[FN_MIN].min_args == 1 && xfn_table[FN_MIN].max_args == -1);
  CHECK(xfn_table[FN_PULSE].min_args == 6 && xfn_table[FN_PULSE].max_args == 6);
  CHECK(xfn_table[FN_IF].min_args == 3 && xfn_table[FN_ATAN2].max_args == 2);
  CHECK(xfn_table[FN_DELAY].min_args == 2 && xfn_table[FN_SQRT].max_args == 1);
  int named = 1;
  for (int i = 0; i < FN__COUNT; i++) named &= xfn_table[i].name != NULL;
  CHECK(named);
  xpool_free(p);
}

/* ---- compiled programs --------------------------------------------------------------------- */

static xnode *rand_expr(xpool *p, rng *r, int depth, const int *ufns);

static xnode *rand_leaf(xpool *p, rng *r) {
  switch (rng_int(r, 6)) {
    case 0:
      return x_time(p);
    case 1: {
      static const double cs[] = {0.5, 2, -1.5, 3, 0.1, 1};
      return num(p, cs[rng_int(r, 6)]);
    }
    default:
      return x_var(p, rng_int(r, 4));
  }
}

static xnode *rand_expr(xpool *p, rng *r, int depth, const int *ufns) {
  if (depth <= 0 || rng_int(r, 5) == 0) return rand_leaf(p, r);
  int choice = rng_int(r, 10);
  if (choice < 2) {
    xkind k = rng_int(r, 4) ? X_NEG : X_NOT;
    return x_un(p, k, rand_expr(p, r, depth - 1, ufns));
  }
  if (choice < 6) {
    xkind k = (xkind)(X_ADD + rng_int(r, X_OR - X_ADD + 1));
    if (rng_int(r, 2)) k = (xkind)(X_ADD + rng_int(r, 4)); /* favour arithmetic */
    return x_bin(p, k, rand_expr(p, r, depth - 1, ufns), rand_expr(p, r, depth - 1, ufns));
  }
  if (choice < 7) return x_ufn(p, ufns[rng_int(r, 3)], rng_int(r, 3), rand_expr(p, r, depth - 1, ufns));
  xfn fn = (xfn)rng_int(r, FN__COUNT);
  int n = xfn_table[fn].min_args;
  if (xfn_table[fn].max_args < 0) n += rng_int(r, 4);
  xnode *args[8];
  for (int i = 0; i < n; i++) args[i] = rand_expr(p, r, depth - 1, ufns);
  return x_fn(p, fn, n, args);
}

static void test_xprog(void) {
  xpool *p = xpool_new();
  int ufns[3] = {tab_ufn(p), lin_ufn(p), pol_ufn(p)};
  rng r = {4242};
  int identical = 1, compared = 0, nonconst = 0, informative = 0;
  for (int iter = 0; iter < 400; iter++) {
    xnode *outs[6];
    outs[0] = rand_expr(p, &r, 5, ufns);
    for (int v = 0; v < 4; v++) outs[1 + v] = x_diff(p, outs[0], v);
    outs[5] = x_diff_time(p, outs[0]);
    nonconst += outs[0]->kind != X_NUM;
    xprog *g = xprog_compile(p, 6, outs);
    for (int k = 0; k < 4; k++) {
      double vars[4], res[6];
      for (int j = 0; j < 4; j++) vars[j] = rng_range(&r, -3, 3);
      if (k == 3) vars[1] = vars[0]; /* ties for comparisons, min, max */
      hist hs = {p, vars};
      xeval ev = {vars, rng_range(&r, 0, 10), k & 1 ? past_value : NULL, &hs};
      xprog_eval(g, &ev, res);
      for (int o = 0; o < 6; o++) {
        double want = x_eval(p, outs[o], &ev);
        compared++;
        informative += isfinite(want) && want != 0;
        if (!same_value(res[o], want)) {
          if (identical) {
            char *s = show(p, outs[o]);
            fprintf(stderr, "xprog %.17g != x_eval %.17g for %s\n", res[o], want, s);
            free(s);
          }
          identical = 0;
        }
      }
    }
    xprog_free(g);
  }
  CHECK(identical);
  CHECK(compared == 400 * 4 * 6);
  CHECK(nonconst > 300);
  CHECK(informative > 1500); /* not just zeros and NaNs compared */

  /* common subexpressions are computed once */
  xnode *x = x_var(p, 0), *y = x_var(p, 1);
  xnode *s = x_add(p, FN1(p, FN_SIN, x), y);
  xnode *e = x_add(p, x_mul(p, s, s), FN1(p, FN_SIN, x));
  xprog *g = xprog_compile(p, 1, &e);
  CHECK(tree_size(e) == 12);
  CHECK(xprog_size(g) == 6); /* x, y, sin(x), s, s*s, the sum */
  CHECK(xprog_size(g) < tree_size(e));
  xprog_free(g);
  /* outputs share work too: the value and its gradient in one program */
  xnode *outs[3] = {e, x_diff(p, e, 0), x_diff(p, e, 1)};
  int separate = 0;
  for (int i = 0; i < 3; i++) {
    g = xprog_compile(p, 1, &outs[i]);
    separate += xprog_size(g);
    xprog_free(g);
  }
  g = xprog_compile(p, 3, outs);
  CHECK(xprog_size(g) < separate);
  xprog_free(g);

  /* constant outputs, repeated outputs, no outputs */
  xnode *co[3] = {num(p, 2.5), x, x};
  g = xprog_compile(p, 3, co);
  double vars[2] = {7, 8}, res[3];
  xeval ev = {vars, 0, NULL, NULL};
  xprog_eval(g, &ev, res);
  CHECK(res[0] == 2.5 && res[1] == 7 && res[2] == 7);
  CHECK(xprog_size(g) == 1);
  xprog_free(g);
  g = xprog_compile(p, 0, NULL);
  xprog_eval(g, &ev, res);
  CHECK(xprog_size(g) == 0);
  xprog_free(g);

  /* a wide min and a 6-argument pulse go through the argument list */
  xnode *wide[12];
  for (int i = 0; i < 12; i++) wide[i] = x_mul(p, x_var(p, i % 2), num(p, i + 1));
  xnode *m = x_fn(p, FN_MIN, 12, wide);
  g = xprog_compile(p, 1, &m);
  xprog_eval(g, &ev, res);
  CHECK(res[0] == 7 && res[0] == x_eval(p, m, &ev));
  xprog_free(g);

  /* the program outlives the pool (no delay inside) */
  xnode *uf = x_add(p, x_ufn(p, ufns[0], 0, x), x_ufn(p, ufns[2], 1, y));
  g = xprog_compile(p, 1, &uf);
  double want = x_eval(p, uf, &ev);
  xpool_free(p);
  xprog_eval(g, &ev, res);
  CHECK(res[0] == want);
  CHECK(want == -2 + (-2 + 6 * 8 + 1.5 * 64)); /* tb(7) + pl'(8) */
  xprog_free(g);
}

int main(void) {
  test_hashcons();
  test_simplify();
  test_fold();
  test_random();
  test_ufn();
  test_print();
  test_diff();
  test_time_derivatives();
  test_predicates();
  test_xprog();
  return test_summary("expr");
}
