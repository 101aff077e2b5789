/* run.h — running every analysis section of a model (run.c). */
#ifndef MPSIM_RUN_H
#define MPSIM_RUN_H

#include <stdio.h>

#include "model.h"

typedef struct run_input {
  const ast_file *ast;        /* for sweeps, which re-elaborate */
  const elab_opts *eopts;
  mp_model *model;            /* the nominal model */
  struct mp_system *sys;      /* its formulated system, built once (NULL: build it) */
  const char *outdir;         /* -o DIR, or NULL */
  int dynast;                 /* --dynast */
  int quiet;
  double rtol, atol;          /* --rtol / --atol, 0 when not given */
  const char *plot;           /* --plot SPEC, or NULL (plot.h) */
} run_input;

/* Runs the sections in file order, prints their tables to out and writes the files. Returns the
 * exit status of analyses.md 5: 0, 1 (a structural model error), 2 (a numerical failure, or a
 * section not supported yet), 3 (the files could not be written). */
int run_model(const run_input *in, mp_diags *d, FILE *out);

#endif
