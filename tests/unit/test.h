/* test.h — the smallest unit-test harness: CHECK macros that count, and a summary line.
 *
 * A test program calls its test functions from main() and returns test_summary(), which prints
 * `NAME: N passed, N failed` and returns the exit status. Each CHECK is one counted assertion.
 */
#ifndef MPSIM_TEST_H
#define MPSIM_TEST_H

#include <math.h>
#include <stdio.h>
#include <string.h>

static int test_passed, test_failed;

#define CHECK(cond)                                                              \
  do {                                                                           \
    if (cond) {                                                                  \
      test_passed++;                                                             \
    } else {                                                                     \
      test_failed++;                                                             \
      fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);  \
    }                                                                            \
  } while (0)

/* |a - b| <= abstol + reltol*|b| */
#define CHECK_NEAR(a, b, abstol, reltol)                                              \
  do {                                                                                \
    double a_ = (a), b_ = (b);                                                        \
    if (fabs(a_ - b_) <= (abstol) + (reltol)*fabs(b_)) {                              \
      test_passed++;                                                                  \
    } else {                                                                          \
      test_failed++;                                                                  \
      fprintf(stderr, "%s:%d: CHECK_NEAR failed: %s = %.17g, expected %s = %.17g\n",  \
              __FILE__, __LINE__, #a, a_, #b, b_);                                    \
    }                                                                                 \
  } while (0)

#define CHECK_STR(a, b)                                                                \
  do {                                                                                 \
    const char *a_ = (a), *b_ = (b);                                                   \
    if (a_ && b_ && strcmp(a_, b_) == 0) {                                             \
      test_passed++;                                                                   \
    } else {                                                                           \
      test_failed++;                                                                   \
      fprintf(stderr, "%s:%d: CHECK_STR failed: %s = \"%s\", expected \"%s\"\n",       \
              __FILE__, __LINE__, #a, a_ ? a_ : "(null)", b_ ? b_ : "(null)");         \
    }                                                                                  \
  } while (0)

static inline int test_summary(const char *name) {
  printf("%s: %d passed, %d failed\n", name, test_passed, test_failed);
  return test_failed ? 1 : 0;
}

#endif
