/* front_bench.c — times the front end in-process.
 *
 * usage: front_bench [-n REPEAT] FILE...
 * For each file it prints the mean wall time of (a) lex + parse + elaborate, through the internal
 * entry points, and (b) a whole `mpsim check` load through the public API, which also formulates
 * the model and runs the structural checks. Build: see bench/README.md.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "ast.h"
#include "model.h"
#include "mpsim.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
  int repeat = 200, first = 1;
  if (argc > 2 && strcmp(argv[1], "-n") == 0) {
    repeat = atoi(argv[2]);
    first = 3;
  }
  printf("%-52s %14s %14s\n", "file", "parse+elab", "check (all)");
  for (int i = first; i < argc; i++) {
    int status = 0;
    double t0 = now();
    for (int r = 0; r < repeat; r++) {
      mp_diags d;
      diag_init(&d);
      arena a;
      arena_init(&a);
      mp_source *src = diag_read_source(&d, argv[i]);
      if (!src) {
        fprintf(stderr, "cannot read %s\n", argv[i]);
        return 1;
      }
      ast_file *f = parse_source(src, 0, &a, &d);
      elab_opts o;
      memset(&o, 0, sizeof o);
      mp_model *m = d.nerrors ? NULL : elab_model(f, &o, &d);
      status |= m == NULL;
      model_free(m);
      arena_free(&a);
      diag_free(&d);
    }
    double pe = (now() - t0) / repeat;
    t0 = now();
    for (int r = 0; r < repeat; r++) {
      mp_session *s = mp_session_new();
      status |= mp_session_load(s, argv[i]);
      mp_session_free(s);
    }
    double all = (now() - t0) / repeat;
    printf("%-52s %11.3f ms %11.3f ms%s\n", argv[i], pe * 1e3, all * 1e3, status ? "  (errors)" : "");
  }
  return 0;
}
