/* main.c — the mpsim command line (analyses.md section 5): argument parsing and exit statuses.
 * Everything else lives in libmpsim. */
#if defined(__linux__) && !defined(_DEFAULT_SOURCE)
#define _DEFAULT_SOURCE /* sbrk, madvise */
#endif
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "mpsim.h"

#if defined(__linux__) && defined(__GLIBC__)
#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>
#endif

static const char usage_text[] =
    "usage: mpsim [run] FILE [options]    run every analysis section in order\n"
    "       mpsim check FILE [options]    parse and elaborate, report every error, print the model summary\n"
    "       mpsim equations FILE          print the formulated equations\n"
    "       mpsim params FILE [options]   list parameters with values, units and descriptions\n"
    "       mpsim COMMAND --help          help on one command\n"
    "\n"
    "options:\n"
    "  -o DIR          write result files (CSV per analysis, JSON summary) into DIR\n"
    "  --dynast        also write the classic DIR/STEM.O result file\n"
    "  --plot SPEC     draw the results through gnuplot: FILE.svg, FILE.png, FILE.pdf, - (the\n"
    "                  terminal), items, x:y pairs, points (details: mpsim run --help)\n"
    "  -D name=value   override a parameter (repeatable)\n"
    "  -L DIR          search DIR for submodel libraries NAME.dyn (repeatable)\n"
    "  --rtol X        relative tolerance of the transient analysis (default 1e-6)\n"
    "  --atol X        absolute tolerance (default 1e-9)\n"
    "  --quiet, -q     no progress line, no notes\n"
    "  --version       print the version\n"
    "  --help          print this help\n"
    "\n"
    "exit status: 0 success, 1 the model is wrong, 2 an analysis failed numerically,\n"
    "             3 usage or I/O error. See mpsim(1) and docs/ for the problem language.\n";

static const char *const command_help[][2] = {
    {"run", "usage: mpsim [run] FILE [options]\n"
            "Parses and elaborates FILE, then runs its analysis sections (*TR, *AC, *PZ, *TRA, *FRE)\n"
            "in file order and prints their tables; -o DIR writes CSV files and a JSON summary.\n"
            "\n"
            "options:\n"
            "  -o DIR          write DIR/STEM.N.KIND.csv per analysis, DIR/STEM.json (N = section)\n"
            "  --dynast        also write the classic result file DIR/STEM.O\n"
            "  --plot SPEC     draw the results through gnuplot (repeatable; see below)\n"
            "  -D name=value   override a parameter (repeatable)\n"
            "  -L DIR          search DIR for submodel libraries NAME.dyn (repeatable)\n"
            "  --rtol X        relative tolerance of the transient analysis (default 1e-6)\n"
            "  --atol X        absolute tolerance (default 1e-9)\n"
            "  --quiet, -q     no progress line, no notes\n"
            "\n"
            "--plot SPEC is a comma-separated list of:\n"
            "  FILE.svg, FILE.png, FILE.pdf   the picture (default STEM.svg, in DIR with -o DIR)\n"
            "  -              draw in the terminal\n"
            "  item           draw only the items named (as printed; case and spaces ignored)\n"
            "  a+b            draw items a and b in one panel whatever their units\n"
            "  x:y            draw item y against item x (trajectory, phase plane)\n"
            "  points         mark the computed points\n"
            "Items are drawn against time (*TR, *TRA), the swept parameter (DC sweep), as a Bode\n"
            "diagram (*AC, *FRE) or as a pole-zero map (*PZ, with -o DIR); one panel per unit, one\n"
            "curve per value of a SWEEP. Beside FILE.svg mpsim leaves FILE.dat (the numbers) and\n"
            "FILE.gp (the gnuplot script: edit it and run 'gnuplot FILE.gp' in that folder). With\n"
            "several analyses, FILE.svg becomes FILE.N.KIND.svg for each. gnuplot is the Debian or\n"
            "Ubuntu package gnuplot-nox.\n"
            "\n"
            "examples:\n"
            "  mpsim examples/quarter_car.dyn --plot quarter_car.svg\n"
            "  mpsim examples/m4_dry_friction.dyn --plot xB:Bx,phase.png\n"
            "  mpsim examples/m7_4_seismograph.dyn -o out --plot -\n"},
    {"check", "usage: mpsim check FILE [-D name=value] [-L DIR]\n"
              "Parses and elaborates FILE and reports every error it finds as\n"
              "  file:line:col: error: message\n"
              "with the source line and a caret. When the model is correct it prints a summary:\n"
              "title, nodes, elements by type, signals, variables, parameters and analyses.\n"
              "Exit status 0 when the model is correct, 1 when it is not, 3 for usage or I/O errors.\n"},
    {"equations", "usage: mpsim equations FILE\n"
                  "Prints the extended nodal equations of the model as the course's tables.\n"},
    {"params", "usage: mpsim params FILE [-D name=value] [-L DIR]\n"
               "Lists every parameter (top-level ones and those of submodel instances, as\n"
               "instance.name) with its value, unit and description taken from '::[unit] text'\n"
               "comments. -D overrides are shown with their new value.\n"},
};

static int usage_error(const char *msg, const char *arg) {
  fprintf(stderr, "mpsim: %s%s%s\n", msg, arg ? " " : "", arg ? arg : "");
  fprintf(stderr, "Try 'mpsim --help'.\n");
  return MP_USAGE_ERROR;
}

/* False for a word of a --plot SPEC that is plainly a picture of a format mpsim does not draw
 * (plot.jpg, out/plot.eps), so the mistake is reported before a long run. Without a '/', items
 * like V.ps or I.car.gif pass (their stem is a variable prefix or holds a dot); the library
 * checks the rest after the run (plot.h). */
static int plot_word_ok(const char *w, size_t n) {
  static const char *const bad[] = {".jpg", ".jpeg", ".gif", ".eps", ".ps", ".bmp", ".tif", ".tiff", ".webp", ".html"};
  static const char *const prefix[] = {"V", "I", "VD", "ID", "V2", "I2", "VD2", "ID2"};
  while (n && (*w == ' ' || *w == '\t')) w++, n--;
  while (n && (w[n - 1] == ' ' || w[n - 1] == '\t')) n--;
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
    size_t m = strlen(bad[k]), stem = n - m;
    if (n <= m || strncasecmp(w + stem, bad[k], m) != 0) continue;
    if (memchr(w, '/', n)) return 0;
    if (memchr(w, '.', stem)) return 1;
    for (size_t j = 0; j < sizeof prefix / sizeof prefix[0]; j++)
      if (strlen(prefix[j]) == stem && strncasecmp(w, prefix[j], stem) == 0) return 1;
    return 0;
  }
  return 1;
}

/* --plot SPEC, repeatable: the specs are joined with commas. */
static int add_plot(char **plot, const char *spec) {
  int depth = 0;
  const char *w = spec;
  for (const char *p = spec;; p++) {
    if (*p == '(') depth++;
    else if (*p == ')' && depth) depth--;
    if (*p == 0 || (*p == ',' && depth == 0)) {
      if (!plot_word_ok(w, (size_t)(p - w))) {
        fprintf(stderr, "mpsim: --plot: cannot draw '%.*s': a plot file name ends in .svg, .png or .pdf "
                        "(or is - for the terminal)\n", (int)(p - w), w);
        return MP_USAGE_ERROR;
      }
      if (!*p) break;
      w = p + 1;
    }
  }
  size_t old = *plot ? strlen(*plot) : 0, n = strlen(spec);
  char *s = realloc(*plot, old + n + 2);
  if (!s) return MP_USAGE_ERROR;
  if (old) s[old++] = ',';
  memcpy(s + old, spec, n + 1);
  *plot = s;
  return MP_OK;
}

/* The process's heap, set up for a run that allocates a lot once and frees little: a model of a few
 * thousand elements fills some 10-30 MB of tokens, syntax tree, expression nodes and programs, and
 * a first touch of each 4 KiB page is a page fault (on a virtual machine some 5-10 us each: ~1800
 * of them took half of a 45 ms run). So the heap grows in one large step (M_TOP_PAD), big arrays
 * come from it too rather than from separate mappings (M_MMAP_THRESHOLD) that are faulted page by
 * page and unmapped on free, nothing is given back to the system before exit (M_TRIM_THRESHOLD),
 * and the kernel is asked for transparent huge pages on that first region, where it offers them
 * on request (THP mode "madvise"): one fault per 2 MiB. Advisory only: results are the same.
 * docs/decisions.md, "The command line's heap". Skipped under sanitizers (their own allocator). */
static void tune_heap(void) {
#if defined(__linux__) && defined(__GLIBC__) && defined(MADV_HUGEPAGE) && !defined(__SANITIZE_ADDRESS__)
  const size_t pad = (size_t)64 << 20, huge = (size_t)2 << 20;
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  mallopt(M_TOP_PAD, (int)pad);
  /* an allocation bigger than what the heap has left (something may have allocated before main:
   * the heap's first 132 KiB may exist already) grows it, by pad more */
  char *p = malloc((size_t)1 << 20);
  char *top = sbrk(0);
  if (p && top != (char *)-1 && top > p && (size_t)(top - p) <= 2 * pad) {
    uintptr_t b = ((uintptr_t)p + huge - 1) & ~(uintptr_t)(huge - 1);
    uintptr_t e = (uintptr_t)top & ~(uintptr_t)(huge - 1);
    if (e > b) (void)madvise((void *)b, e - b, MADV_HUGEPAGE);
  }
  free(p);
#endif
}

static int print_help(const char *cmd) {
  for (size_t i = 0; i < sizeof command_help / sizeof command_help[0]; i++)
    if (cmd && strcmp(cmd, command_help[i][0]) == 0) {
      fputs(command_help[i][1], stdout);
      return MP_OK;
    }
  fputs(usage_text, stdout);
  return MP_OK;
}

int main(int argc, char **argv) {
  tune_heap();
  const char *cmd = NULL, *file = NULL;
  int i = 1;
  if (i < argc && (strcmp(argv[i], "run") == 0 || strcmp(argv[i], "check") == 0 ||
                   strcmp(argv[i], "equations") == 0 || strcmp(argv[i], "params") == 0))
    cmd = argv[i++];
  mp_session *s = mp_session_new();
  int status = MP_OK;
  mp_run_options ro = {0};
  char *plot = NULL;
  for (; i < argc; i++) {
    const char *a = argv[i];
    int has_value = i + 1 < argc;
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
      mp_session_free(s);
      return print_help(cmd);
    } else if (strcmp(a, "--version") == 0) {
      printf("mpsim %s\n", MPSIM_VERSION);
      mp_session_free(s);
      return MP_OK;
    } else if (strcmp(a, "-D") == 0 || strncmp(a, "-D", 2) == 0) {
      const char *v = a[2] ? a + 2 : (has_value ? argv[++i] : NULL);
      if (!v) status = usage_error("-D needs name=value", NULL);
      else if (mp_session_define(s, v) != MP_OK) status = MP_USAGE_ERROR;
    } else if (strcmp(a, "-L") == 0 || strncmp(a, "-L", 2) == 0) {
      const char *v = a[2] ? a + 2 : (has_value ? argv[++i] : NULL);
      if (!v) status = usage_error("-L needs a folder", NULL);
      else mp_session_add_libdir(s, v);
    } else if (strcmp(a, "-o") == 0 || strcmp(a, "--plot") == 0 || strcmp(a, "--rtol") == 0 ||
               strcmp(a, "--atol") == 0) {
      if (!has_value) {
        status = usage_error("missing value after", a);
      } else if (strcmp(a, "-o") == 0) {
        ro.outdir = argv[++i];
      } else if (strcmp(a, "--plot") == 0) {
        status = add_plot(&plot, argv[++i]);
      } else {
        char *end;
        double v = strtod(argv[++i], &end);
        if (*end || !(v > 0)) status = usage_error("expected a positive number after", a);
        else if (strcmp(a, "--rtol") == 0) ro.rtol = v;
        else ro.atol = v;
      }
    } else if (strncmp(a, "--plot=", 7) == 0) {
      status = add_plot(&plot, a + 7);
    } else if (strcmp(a, "--dynast") == 0) {
      ro.dynast = 1;
    } else if (strcmp(a, "--quiet") == 0 || strcmp(a, "-q") == 0) {
      ro.quiet = 1;
    } else if (a[0] == '-' && a[1]) {
      status = usage_error("unknown option", a);
    } else if (!file) {
      file = a;
    } else {
      status = usage_error("more than one problem file:", a);
    }
    if (status) break;
  }
  if (!status && !file) status = usage_error("no problem file given", NULL);
  if (status) {
    mp_session_print_diagnostics(s, stderr);
    mp_session_free(s);
    free(plot);
    return status;
  }
  ro.plot = plot;
  if (!cmd) cmd = "run";
  status = mp_session_load(s, file);
  mp_session_print_diagnostics(s, stderr);
  if (status == MP_OK) {
    if (strcmp(cmd, "check") == 0) {
      mp_session_print_summary(s, stdout);
    } else if (strcmp(cmd, "params") == 0) {
      mp_session_print_params(s, stdout);
    } else if (strcmp(cmd, "equations") == 0) {
      status = mp_session_print_equations(s, stdout);
      mp_session_print_diagnostics(s, stderr);
    } else {
      status = mp_session_run(s, &ro, stdout);
      fflush(stdout);
      mp_session_print_diagnostics(s, stderr);
    }
  } else if (mp_session_error_count(s) > 0 && status == MP_MODEL_ERROR) {
    int n = mp_session_error_count(s);
    fprintf(stderr, "mpsim: %d error%s in %s\n", n, n == 1 ? "" : "s", file);
  }
  mp_session_free(s);
  free(plot);
  return status;
}
