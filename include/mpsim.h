/* mpsim.h — the public interface of libmpsim.
 *
 * mpsim reads a problem file in the DYNAST-style multipole-diagram language, elaborates it into a
 * flat model and runs its analyses. A session (mp_session) holds the options, the diagnostics and
 * the model; the command-line program is a thin layer over these calls.
 *
 *   mp_session *s = mp_session_new();
 *   mp_session_define(s, "m=2");           // like -D m=2
 *   int st = mp_session_load(s, "ball.dyn");
 *   mp_session_print_diagnostics(s, stderr);
 *   if (st == 0) mp_session_print_summary(s, stdout);
 *   mp_session_free(s);
 */
#ifndef MPSIM_H
#define MPSIM_H

#include <stddef.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

#define MPSIM_VERSION "0.1.0"

/* Exit statuses of analyses.md section 5. */
enum {
  MP_OK = 0,          /* success */
  MP_MODEL_ERROR = 1, /* the model is wrong (syntax, names, structure); nothing computed */
  MP_NUM_ERROR = 2,   /* an analysis failed numerically (or is not supported yet) */
  MP_USAGE_ERROR = 3  /* usage or I/O error */
};

typedef struct mp_session mp_session;

mp_session *mp_session_new(void);
void mp_session_free(mp_session *s);

/* -D name=value: override a top-level parameter. Returns MP_USAGE_ERROR for a malformed
 * argument (the reason is in the diagnostics). */
int mp_session_define(mp_session *s, const char *name_eq_value);
/* -L DIR: a folder searched for submodel libraries (in the order added). */
void mp_session_add_libdir(mp_session *s, const char *dir);

/* Reads, parses and elaborates a problem file. Returns MP_OK, MP_MODEL_ERROR, or
 * MP_USAGE_ERROR when the file cannot be read. */
int mp_session_load(mp_session *s, const char *path);
/* The same for a problem held in memory; name is used in messages and for the library search
 * (its folder). */
int mp_session_load_text(mp_session *s, const char *name, const char *text, size_t len);

/* Diagnostics collected since the last call, in the form `file:line:col: error: ...` with the
 * source line and a caret. */
void mp_session_print_diagnostics(mp_session *s, FILE *f);
int mp_session_error_count(const mp_session *s);

/* `mpsim check`: title, nodes, elements by type, signals, parameters, analyses. */
void mp_session_print_summary(const mp_session *s, FILE *f);
/* `mpsim params`: each parameter with its value, unit and description. */
void mp_session_print_params(const mp_session *s, FILE *f);

/* `mpsim equations`: formulates the model and prints its equations as the course's tables.
 * Returns MP_OK, or MP_MODEL_ERROR when the structure is wrong (reported in the diagnostics). */
int mp_session_print_equations(mp_session *s, FILE *f);

/* Options of `mpsim run`. */
typedef struct mp_run_options {
  const char *outdir;   /* -o DIR: CSV per analysis, JSON summary; NULL for none */
  int dynast;           /* --dynast: also DIR/STEM.O */
  int quiet;            /* --quiet */
  double rtol, atol;    /* --rtol, --atol; 0 for the defaults */
  const char *plot;     /* --plot SPEC (FILE.svg|png|pdf, -, items, x:y, points); NULL for none */
} mp_run_options;

/* Runs every analysis section in file order, prints the tables to out and writes the files.
 * Returns MP_OK, MP_MODEL_ERROR (structure), MP_NUM_ERROR (a numerical failure, or an analysis
 * not supported yet; what was computed is written) or MP_USAGE_ERROR (files not writable). */
int mp_session_run(mp_session *s, const mp_run_options *o, FILE *out);

#ifdef __cplusplus
}
#endif

#endif
