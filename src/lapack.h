/* lapack.h — the lazily loaded LAPACK of lapack.c. LAPACKE_dgeev, LAPACKE_dggev and
 * LAPACKE_dgebal keep their <lapacke.h> prototypes, openblas_{get,set}_num_threads theirs;
 * this adds why they fail when the library is missing. */
#ifndef MPSIM_LAPACK_H
#define MPSIM_LAPACK_H

void openblas_set_num_threads(int n);
int openblas_get_num_threads(void);

/* NULL when LAPACK is loaded (or loads now), else a message with the install command. */
const char *lapack_error(void);

#endif
