/* form_bench.c — times the stages of loading a model, in one fresh process.
 *
 * usage: form_bench [-n REPEAT] FILE
 * Prints, for lex + parse, elaborate and formulate (form_build) separately, the wall and CPU time
 * and the page faults of the first run (a fresh process, as `mpsim check` sees it), then the mean
 * wall time of REPEAT more runs (default 0) in the same process, whose memory is warm.
 * Build: see bench/README.md.
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "ast.h"
#include "form.h"
#include "model.h"

typedef struct mark {
  double wall, cpu;
  long minflt;
} mark;

static mark now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  struct rusage ru;
  getrusage(RUSAGE_SELF, &ru);
  mark m = {ts.tv_sec + 1e-9 * ts.tv_nsec,
            ru.ru_utime.tv_sec + ru.ru_stime.tv_sec + 1e-6 * (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec),
            ru.ru_minflt};
  return m;
}

static void show(const char *what, mark a, mark b) {
  printf("  %-12s %9.1f ms wall %9.1f ms cpu %8ld page faults\n", what, (b.wall - a.wall) * 1e3, (b.cpu - a.cpu) * 1e3,
         b.minflt - a.minflt);
}

/* One load; with out, the stage marks. Returns nonzero on errors. */
static int load(const char *path, mark *out) {
  mark t[4];
  mp_diags d;
  diag_init(&d);
  arena a;
  arena_init(&a);
  mp_source *src = diag_read_source(&d, path);
  if (!src) {
    fprintf(stderr, "cannot read %s\n", path);
    exit(1);
  }
  t[0] = now();
  ast_file *f = parse_source(src, 0, &a, &d);
  t[1] = now();
  elab_opts o;
  memset(&o, 0, sizeof o);
  mp_model *m = d.nerrors ? NULL : elab_model(f, &o, &d);
  t[2] = now();
  mp_system *s = m ? form_build(m, &d) : NULL;
  t[3] = now();
  int bad = s == NULL;
  form_free(s);
  model_free(m);
  arena_free(&a);
  diag_free(&d);
  if (out) memcpy(out, t, sizeof t);
  return bad;
}

int main(int argc, char **argv) {
  int repeat = 0, first = 1;
  if (argc > 2 && strcmp(argv[1], "-n") == 0) {
    repeat = atoi(argv[2]);
    first = 3;
  }
  if (first >= argc) {
    fprintf(stderr, "usage: form_bench [-n REPEAT] FILE\n");
    return 3;
  }
  const char *path = argv[first];
  mark t[4];
  int bad = load(path, t);
  printf("%s%s\n", path, bad ? "  (errors)" : "");
  show("parse", t[0], t[1]);
  show("elaborate", t[1], t[2]);
  show("formulate", t[2], t[3]);
  show("total", t[0], t[3]);
  if (repeat > 0) {
    mark a = now();
    for (int r = 0; r < repeat; r++) bad |= load(path, NULL);
    mark b = now();
    printf("  warm: %.1f ms per load (mean of %d)\n", (b.wall - a.wall) * 1e3 / repeat, repeat);
  }
  return bad;
}
