/* lapack.c — LAPACK loaded when the first eigenproblem needs it.
 *
 * Linking LAPACKE (OpenBLAS behind it) into the program makes every run pay its loading and
 * start-up — more than a course example's whole analysis — though only *PZ uses it. So the few
 * routines pz.c calls are defined here with their own names and prototypes, and the first call
 * opens liblapacke.so.3 (Debian's liblapacke; OpenBLAS comes in as its dependency). The handle
 * and the resolved entry points are the only process-wide state of libmpsim: written once, then
 * only read. Without the library the LAPACK routines return -1000 (LAPACKE's own errors are
 * negative too, so callers treat it as a failure), the thread setting is a no-op, and
 * lapack_error() says what to install. */
#include <dlfcn.h>
#include <lapacke.h>
#include <stddef.h>

#include "lapack.h"

static void *lapack_handle(void) {
  static void *handle;
  if (!handle) handle = dlopen("liblapacke.so.3", RTLD_NOW | RTLD_LOCAL);
  return handle;
}

/* The entry point `name` of the library, or NULL. */
static void *entry(const char *name) {
  void *h = lapack_handle();
  return h ? dlsym(h, name) : NULL;
}

const char *lapack_error(void) {
  return lapack_handle() ? NULL
                         : "LAPACK could not be loaded (liblapacke.so.3); install it with: "
                           "sudo apt-get install liblapacke libopenblas0";
}

#define RESOLVE(fn, type, name)   \
  static type fn;                 \
  if (!fn) *(void **)&fn = entry(name)

typedef lapack_int (*dgeev_fn)(int, char, char, lapack_int, double *, lapack_int, double *, double *, double *,
                               lapack_int, double *, lapack_int);
typedef lapack_int (*dggev_fn)(int, char, char, lapack_int, double *, lapack_int, double *, lapack_int, double *,
                               double *, double *, double *, lapack_int, double *, lapack_int);
typedef lapack_int (*dgebal_fn)(int, char, lapack_int, double *, lapack_int, lapack_int *, lapack_int *, double *);
typedef void (*setthreads_fn)(int);
typedef int (*getthreads_fn)(void);

lapack_int LAPACKE_dgeev(int layout, char jobvl, char jobvr, lapack_int n, double *a, lapack_int lda, double *wr,
                         double *wi, double *vl, lapack_int ldvl, double *vr, lapack_int ldvr) {
  RESOLVE(fn, dgeev_fn, "LAPACKE_dgeev");
  return fn ? fn(layout, jobvl, jobvr, n, a, lda, wr, wi, vl, ldvl, vr, ldvr) : -1000;
}

lapack_int LAPACKE_dggev(int layout, char jobvl, char jobvr, lapack_int n, double *a, lapack_int lda, double *b,
                         lapack_int ldb, double *alphar, double *alphai, double *beta, double *vl, lapack_int ldvl,
                         double *vr, lapack_int ldvr) {
  RESOLVE(fn, dggev_fn, "LAPACKE_dggev");
  return fn ? fn(layout, jobvl, jobvr, n, a, lda, b, ldb, alphar, alphai, beta, vl, ldvl, vr, ldvr) : -1000;
}

lapack_int LAPACKE_dgebal(int layout, char job, lapack_int n, double *a, lapack_int lda, lapack_int *ilo,
                          lapack_int *ihi, double *scale) {
  RESOLVE(fn, dgebal_fn, "LAPACKE_dgebal");
  return fn ? fn(layout, job, n, a, lda, ilo, ihi, scale) : -1000;
}

void openblas_set_num_threads(int n) {
  RESOLVE(fn, setthreads_fn, "openblas_set_num_threads");
  if (fn) fn(n);
}

int openblas_get_num_threads(void) {
  RESOLVE(fn, getthreads_fn, "openblas_get_num_threads");
  return fn ? fn() : 1;
}
