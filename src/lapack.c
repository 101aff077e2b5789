/* lapack.c — LAPACK loaded when the first eigenproblem needs it.
 *
 * Linking LAPACK (OpenBLAS behind it) into the program makes every run pay its loading and
 * start-up — more than a course example's whole analysis — though only *PZ uses it. So the few
 * routines pz.c calls are defined here with their own names and LAPACKE's prototypes, and the
 * first call opens a library and calls its Fortran routine:
 *   - for small problems (n <= SMALL_N, every course example) Debian's reference LAPACK and BLAS:
 *     linked into the program when the Makefile found their archives (MPSIM_STATIC_REF_LAPACK:
 *     nothing to open; loading them cost about 2 ms of a 9 ms course example), else opened
 *     (liblapack3, libblas3, by their full paths, so that the alternatives' choice does not come
 *     in behind them): 2.5 ms against 8-9 ms for OpenBLAS, whose optimised kernels only pay off
 *     on big dense matrices;
 *   - for bigger ones OpenBLAS (libopenblas.so.0, which carries LAPACK too);
 *   - either one when the other is missing, and as the last resort liblapacke.so.3.
 * The handles and the resolved entry points are the only process-wide state of libmpsim: written
 * once (pthread_once: pz.c calls in from several threads), then only read. Without any library
 * the LAPACK routines return -1000 (LAPACKE's own errors are negative too, so callers treat it as
 * a failure), the thread setting is a no-op, and lapack_error() says what to install. */
#include <dlfcn.h>
#include <lapacke.h>
#include <pthread.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "lapack.h"

#define SMALL_N 400 /* up to this order the reference LAPACK is used when it is there */
#define REF_DIR "/usr/lib/x86_64-linux-gnu/"

static int blas_threads_wanted; /* 0: OpenBLAS's own choice */

typedef void (*setthreads_fn)(int);
typedef int (*getthreads_fn)(void);

/* pz.c calls LAPACK from several threads at once: each library is opened exactly once. */
static void *lapacke_h, *obl_h;
static pthread_once_t lapacke_once = PTHREAD_ONCE_INIT, obl_once = PTHREAD_ONCE_INIT;
#ifndef MPSIM_STATIC_REF_LAPACK
static void *ref_h;
static pthread_once_t ref_once = PTHREAD_ONCE_INIT;
#endif

static void open_lapacke(void) { lapacke_h = dlopen("liblapacke.so.3", RTLD_NOW | RTLD_LOCAL); }

#ifndef MPSIM_STATIC_REF_LAPACK
/* The reference LAPACK, with the reference BLAS loaded first (RTLD_GLOBAL) so that its
 * dependency on libblas.so.3 is met by it and not by the alternatives' choice. */
static void open_ref(void) {
  if (dlopen(REF_DIR "blas/libblas.so.3", RTLD_NOW | RTLD_GLOBAL))
    ref_h = dlopen(REF_DIR "lapack/liblapack.so.3", RTLD_NOW | RTLD_LOCAL);
}
#endif

static void open_openblas(void) {
  obl_h = dlopen("libopenblas.so.0", RTLD_NOW | RTLD_LOCAL);
  setthreads_fn set;
  if (obl_h && blas_threads_wanted > 0 && (*(void **)&set = dlsym(obl_h, "openblas_set_num_threads")))
    set(blas_threads_wanted);
}

static void *lapacke_handle(void) {
  pthread_once(&lapacke_once, open_lapacke);
  return lapacke_h;
}

#ifdef MPSIM_STATIC_REF_LAPACK
/* The reference LAPACK linked into the program (Makefile: REF_LAPACK_LIBS): nothing to open;
 * its routines are those lapacke.h declares. */
static void *ref_routine(const char *name) {
  if (strcmp(name, "dgeev_") == 0) return (void *)dgeev_;
  if (strcmp(name, "dggev_") == 0) return (void *)dggev_;
  if (strcmp(name, "dgebal_") == 0) return (void *)dgebal_;
  return NULL;
}
static void *ref_handle(void) { return (void *)1; } /* always there */
#else
static void *ref_handle(void) {
  pthread_once(&ref_once, open_ref);
  return ref_h;
}
#endif

static void *openblas_handle(void) {
  pthread_once(&obl_once, open_openblas);
  return obl_h;
}

/* The entry point `name` of LAPACKE, or NULL. */
static void *entry(const char *name) {
  void *h = lapacke_handle();
  return h ? dlsym(h, name) : NULL;
}

/* The Fortran routine `name` for an order-n problem, or NULL (then LAPACKE is tried). */
static void *ref_entry(const char *name, int n) {
#ifdef MPSIM_STATIC_REF_LAPACK
  void *h = n <= SMALL_N ? NULL : openblas_handle();
  if (!h) return ref_routine(name);
#else
  void *h = n <= SMALL_N ? ref_handle() : NULL;
  if (!h) h = openblas_handle();
  if (!h) h = ref_handle();
#endif
  return h ? dlsym(h, name) : NULL;
}

const char *lapack_error(void) {
  return ref_handle() || openblas_handle() || lapacke_handle() ? NULL
                                          : "LAPACK could not be loaded (liblapacke.so.3); install it with: "
                                            "sudo apt-get install liblapacke libopenblas0";
}

/* The Fortran routines (gfortran passes the lengths of character arguments last). */
typedef void (*f_dgeev)(const char *, const char *, const int *, double *, const int *, double *, double *,
                        double *, const int *, double *, const int *, double *, const int *, int *, size_t, size_t);
typedef void (*f_dggev)(const char *, const char *, const int *, double *, const int *, double *, const int *,
                        double *, double *, double *, double *, const int *, double *, const int *, double *,
                        const int *, int *, size_t, size_t);
typedef void (*f_dgebal)(const char *, const int *, double *, const int *, int *, int *, double *, int *, size_t);

/* Work arrays of the size a workspace query (lwork = -1) returned in q. */
static double *work_of(double q, int *lwork) {
  *lwork = q > 1 ? (int)q : 1;
  return malloc(sizeof(double) * (size_t)*lwork);
}

#define RESOLVE(fn, type, name)   \
  static type fn;                 \
  if (!fn) *(void **)&fn = entry(name)

typedef lapack_int (*dgeev_fn)(int, char, char, lapack_int, double *, lapack_int, double *, double *, double *,
                               lapack_int, double *, lapack_int);
typedef lapack_int (*dggev_fn)(int, char, char, lapack_int, double *, lapack_int, double *, lapack_int, double *,
                               double *, double *, double *, lapack_int, double *, lapack_int);
typedef lapack_int (*dgebal_fn)(int, char, lapack_int, double *, lapack_int, lapack_int *, lapack_int *, double *);
lapack_int LAPACKE_dgeev(int layout, char jobvl, char jobvr, lapack_int n, double *a, lapack_int lda, double *wr,
                         double *wi, double *vl, lapack_int ldvl, double *vr, lapack_int ldvr) {
  f_dgeev f = layout == LAPACK_COL_MAJOR ? (f_dgeev)ref_entry("dgeev_", n) : NULL;
  if (f) {
    int nn = n, lw = -1, info = 0;
    double q = 0;
    f(&jobvl, &jobvr, &nn, a, &lda, wr, wi, vl, &ldvl, vr, &ldvr, &q, &lw, &info, 1, 1);
    double *w = work_of(q, &lw);
    if (!w) return -1000;
    f(&jobvl, &jobvr, &nn, a, &lda, wr, wi, vl, &ldvl, vr, &ldvr, w, &lw, &info, 1, 1);
    free(w);
    return info;
  }
  RESOLVE(fn, dgeev_fn, "LAPACKE_dgeev");
  return fn ? fn(layout, jobvl, jobvr, n, a, lda, wr, wi, vl, ldvl, vr, ldvr) : -1000;
}

lapack_int LAPACKE_dggev(int layout, char jobvl, char jobvr, lapack_int n, double *a, lapack_int lda, double *b,
                         lapack_int ldb, double *alphar, double *alphai, double *beta, double *vl, lapack_int ldvl,
                         double *vr, lapack_int ldvr) {
  f_dggev f = layout == LAPACK_COL_MAJOR ? (f_dggev)ref_entry("dggev_", n) : NULL;
  if (f) {
    int nn = n, lw = -1, info = 0;
    double q = 0;
    f(&jobvl, &jobvr, &nn, a, &lda, b, &ldb, alphar, alphai, beta, vl, &ldvl, vr, &ldvr, &q, &lw, &info, 1, 1);
    double *w = work_of(q, &lw);
    if (!w) return -1000;
    f(&jobvl, &jobvr, &nn, a, &lda, b, &ldb, alphar, alphai, beta, vl, &ldvl, vr, &ldvr, w, &lw, &info, 1, 1);
    free(w);
    return info;
  }
  RESOLVE(fn, dggev_fn, "LAPACKE_dggev");
  return fn ? fn(layout, jobvl, jobvr, n, a, lda, b, ldb, alphar, alphai, beta, vl, ldvl, vr, ldvr) : -1000;
}

lapack_int LAPACKE_dgebal(int layout, char job, lapack_int n, double *a, lapack_int lda, lapack_int *ilo,
                          lapack_int *ihi, double *scale) {
  f_dgebal f = layout == LAPACK_COL_MAJOR ? (f_dgebal)ref_entry("dgebal_", n) : NULL;
  if (f) {
    int nn = n, info = 0;
    f(&job, &nn, a, &lda, ilo, ihi, scale, &info, 1);
    return info;
  }
  RESOLVE(fn, dgebal_fn, "LAPACKE_dgebal");
  return fn ? fn(layout, job, n, a, lda, ilo, ihi, scale) : -1000;
}

/* Neither loads OpenBLAS: a setting made before it is loaded is applied when it is. */
void openblas_set_num_threads(int n) {
  blas_threads_wanted = n;
  void *h = dlopen("libopenblas.so.0", RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD);
  setthreads_fn fn = NULL;
  if (h) {
    *(void **)&fn = dlsym(h, "openblas_set_num_threads");
    dlclose(h); /* RTLD_NOLOAD took a reference */
  }
  if (fn && n > 0) fn(n);
}

int openblas_get_num_threads(void) {
  void *h = dlopen("libopenblas.so.0", RTLD_NOW | RTLD_LOCAL | RTLD_NOLOAD);
  getthreads_fn fn = NULL;
  if (h) {
    *(void **)&fn = dlsym(h, "openblas_get_num_threads");
    dlclose(h);
  }
  return fn ? fn() : blas_threads_wanted;
}
