/* diag.h — source files and diagnostics.
 *
 * Every stage reports problems as records (file, line, column, severity, message) collected in an
 * mp_diags list; nothing deep inside prints. diag_print() writes them in the form of
 * language.md section 6: `file:line:col: error: message`, then the source line and a caret.
 */
#ifndef MPSIM_DIAG_H
#define MPSIM_DIAG_H

#include <stdio.h>

#include "util.h"

typedef struct mp_source {
  char *name;    /* path as given; owned */
  char *text;    /* contents, NUL-terminated; owned */
  size_t len;
} mp_source;

/* A position in a source. src may be NULL for positions that have no text (command line). */
typedef struct mp_loc {
  const mp_source *src;
  int line, col;    /* 1-based; 0 when unknown */
} mp_loc;

enum { DIAG_ERROR, DIAG_WARNING, DIAG_NOTE };

typedef struct mp_diag {
  int severity;
  mp_loc loc;
  char *msg;     /* owned */
} mp_diag;

#define DIAG_MAX_ERRORS 20

typedef struct mp_diags {
  VEC(mp_diag) list;
  int nerrors, nwarnings;
  int suppressed;             /* errors beyond DIAG_MAX_ERRORS, counted but not kept */
  VEC(mp_source *) sources;   /* every source read, owned */
} mp_diags;

void diag_init(mp_diags *d);
void diag_free(mp_diags *d);

/* Reads a whole file into a new source owned by d. Returns NULL (and sets errno) on failure. */
mp_source *diag_read_source(mp_diags *d, const char *path);
/* Makes a source from memory (copied). */
mp_source *diag_add_source(mp_diags *d, const char *name, const char *text, size_t len);

void diag_error(mp_diags *d, mp_loc loc, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
void diag_warning(mp_diags *d, mp_loc loc, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
void diag_note(mp_diags *d, mp_loc loc, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
void diag_vadd(mp_diags *d, int severity, mp_loc loc, const char *fmt, va_list ap);

/* True once the error limit is reached: callers stop producing more. */
int diag_full(const mp_diags *d);

/* Prints every record in order, with source line and caret where the location has a source. */
void diag_print(const mp_diags *d, FILE *f);
/* Prints the records from index `from` on; returns the new count (for the next call). */
int diag_print_from(const mp_diags *d, int from, FILE *f);

#endif
