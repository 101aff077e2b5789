/* results.h — what the analyses hand to the writers: tables of numbers with their headers, and
 * the statistics of each run. The writers (output.c) turn them into the console table, the CSV
 * files, the JSON summary and the DYNAST-style .O file (analyses.md section 4). */
#ifndef MPSIM_RESULTS_H
#define MPSIM_RESULTS_H

#include <stdio.h>

#include "util.h"

typedef struct mp_column {
  char *text;        /* header text: the item as written, "time", the swept parameter, "freq" */
  char *unit;        /* NULL when unknown */
} mp_column;

typedef struct mp_stats {
  long steps, rejected, newton_iters, factorizations, residuals, events;
  double wall_seconds;
} mp_stats;

typedef struct mp_slide {
  char *text;        /* the discontinuous expression whose branches were combined, as written */
  double from, to;   /* entry and exit times (to: NaN when the run ended on the surface) */
  int swept;         /* the run was one of a SWEEP, for the value sweep_value */
  double sweep_value;
} mp_slide;

typedef struct mp_table {
  int section;       /* 1-based index of the analysis section */
  const char *kind;  /* file-name kind: "tr", "dc", "ac", "tra", "fre", "four" */
  char *label;       /* console heading: "transient analysis", "static analysis", ... */
  VEC(mp_column) cols;
  dvec data;         /* row-major, cols.n numbers per row */
  mp_stats stats;
  dvec event_times;  /* where the run restarted at a discontinuity (time or state event) */
  VEC(mp_slide) slides; /* the sliding modes followed (their entries and exits are events too) */
  int failed;        /* the analysis stopped early (rows so far are kept) */
  char *message;     /* why it failed, or NULL */
} mp_table;

typedef struct mp_param_info {
  char *name, *unit, *desc;
  double value;
} mp_param_info;

typedef struct mp_results {
  char *title;       /* may be NULL */
  char *stem;        /* problem file name without folder and .dyn */
  VEC(mp_param_info) params;
  VEC(mp_table *) tables;
} mp_results;

mp_table *table_new(int section, const char *kind, const char *label);
void table_add_col(mp_table *t, const char *text, const char *unit);
/* Appends one row (cols.n values). */
void table_add_row(mp_table *t, const double *row);
int table_rows(const mp_table *t);
void table_free(mp_table *t);
void results_free(mp_results *r);

/* Writers (output.c). The file writers write to a temporary name in dir and rename when
 * complete; they return 0, or -1 with errno set (the caller reports it). */
void out_print_table(FILE *f, const mp_results *r, const mp_table *t);
/* %.*g (prec 1..15, size >= 32) without printf, for tables; the last digit may differ from
 * printf's by one where the value sits on a rounding boundary. */
void out_fmt_g(char *buf, size_t size, int prec, double v);
int out_write_csv(const char *dir, const mp_results *r, const mp_table *t, char **path_out);
int out_write_json(const char *dir, const mp_results *r, char **path_out);
int out_write_dynast(const char *dir, const mp_results *r, char **path_out);

#endif
