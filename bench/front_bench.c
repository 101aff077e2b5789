/* front_bench.c — times lex + parse + elaborate of problem files in-process.
 *
 * usage: front_bench [-n REPEAT] FILE...
 * For each file: loads it REPEAT times through the public API and prints the mean wall time of
 * one load (read, lex, parse, elaborate). Build: make bench/front_bench (see bench/README.md).
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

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
  for (int i = first; i < argc; i++) {
    double t0 = now();
    int status = 0;
    for (int r = 0; r < repeat; r++) {
      mp_session *s = mp_session_new();
      status |= mp_session_load(s, argv[i]);
      mp_session_free(s);
    }
    double dt = (now() - t0) / repeat;
    printf("%-60s %10.3f ms%s\n", argv[i], dt * 1e3, status ? "  (errors)" : "");
  }
  return 0;
}
