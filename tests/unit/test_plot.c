/* test_plot.c — unit tests of --plot (src/plot.c) on synthetic results: every kind of plot
 * (items against time, a sweep, a DC sweep, x:y pairs, items joined with +, markers, a Bode
 * diagram, a pole-zero map from a pz table and from a .pz.txt file) gives a well-formed SVG with
 * the expected number of curves (gnuplot's svg terminal puts each curve in a group
 * <g id="gnuplot_plot_N...">); PNG and PDF files have their headers (and the PNG its size); the
 * terminal plot is drawn on standard output; several tables give one file each; bad SPECs,
 * unknown items and nothing to plot are errors (3); without gnuplot on PATH the status is 3,
 * the message names the package and the data and script are still written; a gnuplot that fails
 * gives 3 with its message and leaves no picture. Also the progress line: the start delay, what
 * it shows, and that it erases itself.
 *
 * The tests that need gnuplot are skipped, with a line saying so, when it is not installed.
 */
#include <dirent.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "plot.h"
#include "test.h"

/* ---- helpers ----------------------------------------------------------------------------------- */

static char tmpdir[256];
static int have_gnuplot;

static char *slurp(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  strbuf b = {0};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) sb_putn(&b, buf, n);
  fclose(f);
  if (len) *len = b.len;
  return sb_take(&b);
}

static char *at(const char *name) {
  strbuf b = {0};
  sb_printf(&b, "%s/%s", tmpdir, name);
  return sb_take(&b);
}

static int exists(const char *name) {
  char *p = at(name);
  struct stat st;
  int ok = stat(p, &st) == 0 && st.st_size > 0;
  free(p);
  return ok;
}

static int count(const char *s, const char *what) {
  int n = 0;
  for (const char *p = s; (p = strstr(p, what)); p += strlen(what)) n++;
  return n;
}

/* Well-formed XML, checked the simple way: tags balance and nest, attribute values are quoted,
 * comments, declarations and CDATA close, entity references end in ';'. Returns 1 when it is. */
static int xml_well_formed(const char *s) {
  char stack[64][64];
  int depth = 0, roots = 0;
  const char *p = s;
  while (*p) {
    if (*p == '&') {
      const char *e = p + 1;
      while (*e && *e != ';' && *e != '<' && *e != ' ' && *e != '&') e++;
      if (*e != ';' || e == p + 1) return 0;
      p = e + 1;
      continue;
    }
    if (*p != '<') {
      p++;
      continue;
    }
    if (!strncmp(p, "<!--", 4)) {
      p = strstr(p + 4, "-->");
      if (!p) return 0;
      p += 3;
    } else if (!strncmp(p, "<![CDATA[", 9)) {
      p = strstr(p + 9, "]]>");
      if (!p) return 0;
      p += 3;
    } else if (p[1] == '?' || p[1] == '!') {
      const char *e = strchr(p, '>');
      if (!e) return 0;
      p = e + 1;
    } else if (p[1] == '/') {
      const char *n = p + 2, *e = n;
      while (*e && *e != '>' && *e != ' ') e++;
      size_t len = (size_t)(e - n);
      if (depth == 0 || strlen(stack[depth - 1]) != len || strncmp(stack[depth - 1], n, len)) return 0;
      depth--;
      p = strchr(e, '>');
      if (!p) return 0;
      p++;
    } else {
      const char *n = p + 1, *e = n;
      while (*e && !strchr(" \t\r\n/>", *e)) e++;
      size_t len = (size_t)(e - n);
      if (len == 0 || len >= 64) return 0;
      /* attributes: name = "value" | 'value' */
      const char *q = e;
      for (;;) {
        while (*q && strchr(" \t\r\n", *q)) q++;
        if (*q == '>' || (q[0] == '/' && q[1] == '>') || !*q) break;
        while (*q && !strchr(" \t\r\n=>", *q)) q++;
        while (*q && strchr(" \t\r\n", *q)) q++;
        if (*q != '=') return 0;
        q++;
        while (*q && strchr(" \t\r\n", *q)) q++;
        if (*q != '"' && *q != '\'') return 0;
        const char *close = strchr(q + 1, *q);
        if (!close || memchr(q + 1, '<', (size_t)(close - q - 1))) return 0;
        q = close + 1;
      }
      if (!*q) return 0;
      if (*q == '/') {
        if (depth == 0) roots++;
        p = q + 2;
      } else {
        if (depth == 0) roots++;
        if (depth == 64) return 0;
        memcpy(stack[depth], n, len);
        stack[depth++][len] = 0;
        p = q + 1;
      }
    }
  }
  return depth == 0 && roots == 1;
}

/* The SVG file: well-formed, its root an <svg>, and its number of curves. -1 when it is not. */
static int svg_curves(const char *name) {
  char *path = at(name);
  char *s = slurp(path, NULL);
  free(path);
  if (!s) return -1;
  int n = xml_well_formed(s) && strstr(s, "<svg") ? count(s, "<g id=\"gnuplot_plot_") : -1;
  free(s);
  return n;
}

static void clear_dir(void) {
  DIR *d = opendir(tmpdir);
  if (!d) return;
  struct dirent *e;
  while ((e = readdir(d))) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    char *p = at(e->d_name);
    unlink(p);
    free(p);
  }
  closedir(d);
}

static int diags_mention(const mp_diags *d, const char *what) {
  for (int i = 0; i < d->list.n; i++)
    if (strstr(d->list.v[i].msg, what)) return 1;
  return 0;
}

/* plot_results with SPEC words naming files inside tmpdir: "@" in spec stands for tmpdir. */
static int plot(const mp_results *r, const char *spec, const char *outdir, mp_diags *d) {
  strbuf b = {0};
  for (const char *p = spec; *p; p++)
    if (*p == '@') sb_puts(&b, tmpdir);
    else sb_putc(&b, *p);
  int st = plot_results(r, sb_str(&b), outdir, 1, d);
  sb_free(&b);
  return st;
}

static void results_init(mp_results *r, const char *title) {
  memset(r, 0, sizeof *r);
  r->title = title ? xstrdup(title) : NULL;
  r->stem = xstrdup("model");
}

/* A transient: time, yA [m], yB [m], F [N], P (no unit); 51 rows; rows at an event (t = 0.5). */
static mp_table *tr_table(int section, int sweep_values) {
  mp_table *t = table_new(section, "tr", "transient analysis");
  if (sweep_values) table_add_col(t, "k", "N/m");
  table_add_col(t, "time", "s");
  table_add_col(t, "yA", "m");
  table_add_col(t, "yB", "m");
  table_add_col(t, "F", "N");
  table_add_col(t, "P", NULL);
  for (int s = 0; s < (sweep_values ? sweep_values : 1); s++)
    for (int i = 0; i <= 50; i++) {
      double tt = i / 50.0, k = 100.0 * (s + 1);
      double row[6], *c = row;
      if (sweep_values) *c++ = k;
      *c++ = tt;
      *c++ = sin(6 * tt) / k;
      *c++ = cos(6 * tt) / k;
      *c++ = tt < 0.5 ? 1 : -1;
      *c++ = i == 25 ? NAN : tt * tt;
      table_add_row(t, row);
    }
  return t;
}

/* A frequency response with two outputs: freq, then |y|, dB(y), arg(y) per output. */
static mp_table *ac_table(int section, const char *kind) {
  mp_table *t = table_new(section, kind, "frequency response");
  table_add_col(t, "freq", "Hz");
  const char *out[] = {"yA", "V.spring"};
  for (int k = 0; k < 2; k++) {
    strbuf b = {0};
    sb_printf(&b, "|%s|", out[k]);
    table_add_col(t, sb_str(&b), NULL);
    b.len = 0;
    sb_printf(&b, "dB(%s)", out[k]);
    table_add_col(t, sb_str(&b), "dB");
    b.len = 0;
    sb_printf(&b, "arg(%s)", out[k]);
    table_add_col(t, sb_str(&b), "°");
    sb_free(&b);
  }
  for (int i = 0; i <= 100; i++) {
    double f = pow(10, -1 + 3 * i / 100.0), w = f / 2; /* second order, resonance at 2 Hz */
    double re = 1 - w * w, im = 0.4 * w, m = 1 / sqrt(re * re + im * im), ph = -atan2(im, re) * 180 / 3.14159265358979323846;
    double row[7] = {f, m, 20 * log10(m), ph, m * w, 20 * log10(m * w), ph + 90};
    table_add_row(t, row);
  }
  return t;
}

/* ---- plots ------------------------------------------------------------------------------------- */

static void test_transient(void) {
  mp_results r;
  results_init(&r, "Two masses — it's \"quoted\"");
  vec_push(r.tables, tr_table(1, 0));
  mp_diags d;
  diag_init(&d);
  CHECK(plot(&r, "@/tr.svg", NULL, &d) == 0);
  /* panels [m] (yA, yB), [N] (F), P: four curves */
  CHECK(svg_curves("tr.svg") == 4);
  CHECK(exists("tr.gp") && exists("tr.dat"));
  char *p = at("tr.dat");
  char *dat = slurp(p, NULL);
  free(p);
  CHECK(dat && strstr(dat, "# columns: 1 time [s] | 2 yA [m] | 3 yB [m] | 4 F [N] | 5 P\n"));
  CHECK(dat && strstr(dat, "\n0.5 ") && strstr(dat, " NaN\n"));
  int rows = 0;
  for (char *l = dat; l && *l; l = strchr(l, '\n') ? strchr(l, '\n') + 1 : l + strlen(l))
    if (*l != '#' && *l != '\n') rows++;
  CHECK(rows == 51);
  free(dat);
  p = at("tr.gp");
  char *gp = slurp(p, NULL);
  free(p);
  CHECK(gp && strstr(gp, "set ylabel 'yA, yB [m]'"));
  CHECK(gp && strstr(gp, "set ylabel 'F [N]'"));
  CHECK(gp && strstr(gp, "set xlabel 'time [s]'"));
  CHECK(gp && strstr(gp, "it's \\\"quoted\\\""));  /* the title, quoted for gnuplot */
  CHECK(gp && strstr(gp, "datafile = 'tr.dat'")); /* rerunnable in its folder */
  CHECK(gp && !strstr(gp, "linespoints"));
  free(gp);

  /* markers; only the items named, [m] items in one panel */
  CHECK(plot(&r, "@/mk.svg, points, yA, YB", NULL, &d) == 0);
  CHECK(svg_curves("mk.svg") == 2);
  p = at("mk.gp");
  gp = slurp(p, NULL);
  free(p);
  CHECK(gp && strstr(gp, "with linespoints") && count(gp, "\nplot ") == 1);
  free(gp);

  /* a+b: one panel whatever the units */
  CHECK(plot(&r, "@/grp.svg,yA+F", NULL, &d) == 0);
  CHECK(svg_curves("grp.svg") == 2);
  p = at("grp.gp");
  gp = slurp(p, NULL);
  free(p);
  CHECK(gp && count(gp, "\nplot ") == 1 && strstr(gp, "set ylabel 'yA [m], F [N]'"));
  free(gp);

  /* x:y pairs: one curve each, in their own panels */
  CHECK(plot(&r, "yA:yB,@/pair.svg,time:F", NULL, &d) == 0);
  CHECK(svg_curves("pair.svg") == 2);
  p = at("pair.gp");
  gp = slurp(p, NULL);
  free(p);
  CHECK(gp && strstr(gp, "set xlabel 'yA [m]'") && strstr(gp, "set ylabel 'yB [m]'") && strstr(gp, "'start'"));
  free(gp);
  CHECK(d.nerrors == 0);
  diag_free(&d);
  results_free(&r);
}

static void test_sweep(void) {
  mp_results r;
  results_init(&r, NULL);
  vec_push(r.tables, tr_table(2, 3));
  /* a DC sweep: first column the swept parameter */
  mp_table *t = table_new(3, "dc", "static sweep");
  table_add_col(t, "m", "kg");
  table_add_col(t, "I.spring", NULL);
  table_add_col(t, "I.Fg", NULL);
  for (int i = 0; i <= 9; i++) table_add_row(t, (double[]){0.1 * (i + 1), -0.981 * (i + 1), 0.981 * (i + 1)});
  vec_push(r.tables, t);
  /* a plain DC: one row, not drawn */
  t = table_new(1, "dc", "static analysis");
  table_add_col(t, "Ay", NULL);
  table_add_row(t, (double[]){0});
  vec_push(r.tables, t);
  mp_diags d;
  diag_init(&d);
  CHECK(plot(&r, "@/sw.svg", NULL, &d) == 0);
  /* several tables: one file each, named by section and kind; ordered by section */
  CHECK(!exists("sw.svg") && !exists("model.1.dc.svg"));
  CHECK(svg_curves("sw.2.tr.svg") == 4 * 3); /* four items, three runs */
  CHECK(svg_curves("sw.3.dc.svg") == 2);
  CHECK(exists("sw.2.tr.gp") && exists("sw.2.tr.dat") && exists("sw.3.dc.dat"));
  char *p = at("sw.2.tr.dat");
  char *dat = slurp(p, NULL);
  free(p);
  CHECK(dat && count(dat, "\n\n\n") == 2 && strstr(dat, "# block 1: k = 200\n"));
  free(dat);
  p = at("sw.2.tr.gp");
  char *gp = slurp(p, NULL);
  free(p);
  CHECK(gp && strstr(gp, "index 2 using 2:3") && strstr(gp, "title 'yA, k = 300'"));
  free(gp);
  p = at("sw.3.dc.gp");
  gp = slurp(p, NULL);
  free(p);
  CHECK(gp && strstr(gp, "set xlabel 'm [kg]'"));
  free(gp);
  /* a pair in a sweep: one trajectory per run */
  CHECK(plot(&r, "@/swp.svg,yA:yB", NULL, &d) == 0);
  CHECK(svg_curves("swp.svg") == 3);
  CHECK(d.nerrors == 0);
  diag_free(&d);
  results_free(&r);
}

static void test_bode(void) {
  mp_results r;
  results_init(&r, "Seismograph");
  vec_push(r.tables, ac_table(1, "ac"));
  mp_diags d;
  diag_init(&d);
  CHECK(plot(&r, "@/bode.svg", NULL, &d) == 0);
  /* dB and phase of each output */
  CHECK(svg_curves("bode.svg") == 4);
  char *p = at("bode.gp");
  char *gp = slurp(p, NULL);
  free(p);
  CHECK(gp && strstr(gp, "set logscale x 10") && strstr(gp, "set ylabel 'magnitude [dB]'") &&
        strstr(gp, "set ylabel 'phase [°]'") && strstr(gp, "set xlabel 'frequency [Hz]'"));
  CHECK(gp && strstr(gp, "title 'V.spring'") && strstr(gp, "set ytics 45"));
  CHECK(gp && !strstr(gp, "using 1:2 ")); /* |y| is not drawn */
  free(gp);
  /* one output by name; FRE tables the same */
  CHECK(plot(&r, "@/bode1.svg,yA", NULL, &d) == 0);
  CHECK(svg_curves("bode1.svg") == 2);
  results_free(&r);
  results_init(&r, NULL);
  vec_push(r.tables, ac_table(4, "fre"));
  CHECK(plot(&r, "@/fre.png", NULL, &d) == 0);
  CHECK(exists("fre.png"));
  CHECK(d.nerrors == 0);
  diag_free(&d);
  results_free(&r);
}

static void test_pz(void) {
  mp_results r;
  results_init(&r, "Two tanks");
  /* from DIR/STEM.N.pz.txt (analyses.md 3) */
  char *p = at("model.2.pz.txt");
  FILE *f = fopen(p, "w");
  free(p);
  CHECK(f != NULL);
  if (!f) return;
  fputs("# poles and zeros\npole 1 -0.5 0 0.0795774715459 1\npole 2 -0.2 1.5 0.24 0.13\npole 3 -0.2 -1.5 0.24 0.13\n"
        "zero 1 -1 0 yA\ngain yA 2\nnum yA 2 2\nden 0.454 0.9 1.4 1\n",
        f);
  fclose(f);
  mp_table *t = table_new(2, "pz", "poles and zeros");
  vec_push(r.tables, t);
  mp_diags d;
  diag_init(&d);
  CHECK(plot(&r, "@/pz.svg", tmpdir, &d) == 0);
  CHECK(svg_curves("pz.svg") == 2); /* poles, zeros of yA */
  p = at("pz.gp");
  char *gp = slurp(p, NULL);
  free(p);
  CHECK(gp && strstr(gp, "set xlabel 'real part [1/s]'") && strstr(gp, "zeros of yA"));
  free(gp);
  p = at("pz.dat");
  char *dat = slurp(p, NULL);
  free(p);
  CHECK(dat && strstr(dat, "-0.2 -1.5\n") && strstr(dat, "# block 1: zeros of yA\n-1 0\n"));
  free(dat);
  results_free(&r);

  /* no pz table: the fresh .pz.txt of the run next to its JSON summary */
  results_init(&r, NULL);
  vec_push(r.tables, tr_table(1, 0));
  p = at("model.json");
  f = fopen(p, "w");
  free(p);
  if (f) fputs("{}\n", f), fclose(f);
  CHECK(plot(&r, "@/both.svg", tmpdir, &d) == 0);
  CHECK(svg_curves("both.1.tr.svg") == 4);
  CHECK(svg_curves("both.2.pz.svg") == 2);
  results_free(&r);

  /* a pz table with columns re, im, zero: no file needed */
  results_init(&r, NULL);
  t = table_new(3, "pz", "poles and zeros");
  table_add_col(t, "re", NULL);
  table_add_col(t, "im", NULL);
  table_add_col(t, "zero", NULL);
  table_add_row(t, (double[]){-1, 2, 0});
  table_add_row(t, (double[]){-1, -2, 0});
  table_add_row(t, (double[]){0, 0, 0});
  vec_push(r.tables, t);
  CHECK(plot(&r, "@/pzt.svg", NULL, &d) == 0);
  CHECK(svg_curves("pzt.svg") == 1);
  CHECK(d.nerrors == 0);
  diag_free(&d);
  results_free(&r);
}

static void test_formats(void) {
  mp_results r;
  results_init(&r, "Formats");
  vec_push(r.tables, tr_table(1, 0));
  mp_diags d;
  diag_init(&d);
  CHECK(plot(&r, "@/f.png", NULL, &d) == 0);
  size_t len = 0;
  char *p = at("f.png");
  unsigned char *png = (unsigned char *)slurp(p, &len);
  free(p);
  CHECK(png && len > 1000 && !memcmp(png, "\x89PNG\r\n\x1a\n", 8) && !memcmp(png + 12, "IHDR", 4));
  if (png && len > 24) {
    unsigned w = (unsigned)png[16] << 24 | (unsigned)png[17] << 16 | (unsigned)png[18] << 8 | png[19];
    unsigned h = (unsigned)png[20] << 24 | (unsigned)png[21] << 16 | (unsigned)png[22] << 8 | png[23];
    CHECK(w == 900);
    CHECK(h == 44 + 3 * 250); /* the title and three panels */
  }
  free(png);
  CHECK(plot(&r, "@/f.PDF", NULL, &d) == 0);
  p = at("f.PDF");
  char *pdf = slurp(p, &len);
  free(p);
  CHECK(pdf && len > 1000 && !strncmp(pdf, "%PDF-", 5));
  int eof = 0; /* the trailer ends the file (the body is binary: no strstr) */
  for (size_t i = len > 32 ? len - 32 : 0; pdf && i + 5 <= len; i++) eof |= !memcmp(pdf + i, "%%EOF", 5);
  CHECK(eof);
  free(pdf);

  /* the terminal: gnuplot's dumb terminal on our standard output */
  char *out = at("term.txt");
  fflush(stdout);
  int saved = dup(1), fd = open(out, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  CHECK(saved >= 0 && fd >= 0);
  dup2(fd, 1);
  close(fd);
  int st = plot(&r, "-", NULL, &d);
  fflush(stdout);
  dup2(saved, 1);
  close(saved);
  CHECK(st == 0);
  char *text = slurp(out, NULL);
  free(out);
  CHECK(text && strstr(text, "Formats — 1. transient analysis") && strstr(text, "time [s]") && count(text, "+-----") >= 6);
  free(text);
  /* nothing left behind by the terminal plot, no picture named after the model */
  CHECK(!exists("model.svg") && !exists("plot1.gp"));
  CHECK(d.nerrors == 0);
  diag_free(&d);
  results_free(&r);
}

/* The default picture is STEM.svg in the -o folder. */
static void test_default_target(void) {
  mp_results r;
  results_init(&r, NULL);
  vec_push(r.tables, tr_table(1, 0));
  mp_diags d;
  diag_init(&d);
  CHECK(plot_results(&r, "points", tmpdir, 0, &d) == 0);
  CHECK(svg_curves("model.svg") == 4);
  CHECK(diags_mention(&d, "plot written to") && diags_mention(&d, "model.svg"));
  diag_free(&d);
  results_free(&r);
}

static void test_errors(void) {
  mp_results r;
  results_init(&r, NULL);
  vec_push(r.tables, tr_table(1, 0));
  mp_diags d;
  diag_init(&d);
  CHECK(plot(&r, "@/x.jpg", NULL, &d) == 3);
  CHECK(diags_mention(&d, "ends in .svg, .png or .pdf"));
  CHECK(plot(&r, "@/a.svg,@/b.svg", NULL, &d) == 3);
  CHECK(plot(&r, "", NULL, &d) == 3);
  CHECK(plot(&r, "yA:", NULL, &d) == 3);
  CHECK(plot(&r, "@/u.svg,nosuch", NULL, &d) == 3);
  CHECK(diags_mention(&d, "no printed item 'nosuch' (the items are: time, yA, yB, F, P)"));
  CHECK(plot(&r, "@/u.svg,yA:nosuch", NULL, &d) == 3);
  CHECK(!exists("u.svg") && !exists("x.jpg"));
  results_free(&r);
  /* nothing to plot: a plain DC result */
  results_init(&r, NULL);
  mp_table *t = table_new(1, "dc", "static analysis");
  table_add_col(t, "Ay", NULL);
  table_add_row(t, (double[]){0});
  vec_push(r.tables, t);
  CHECK(plot(&r, "@/dc.svg", NULL, &d) == 3);
  CHECK(diags_mention(&d, "nothing to plot"));
  CHECK(!exists("dc.svg"));
  diag_free(&d);
  results_free(&r);
}

static void test_missing_gnuplot(void) {
  mp_results r;
  results_init(&r, NULL);
  vec_push(r.tables, tr_table(1, 0));
  mp_diags d;
  diag_init(&d);
  char *old = getenv("PATH") ? xstrdup(getenv("PATH")) : NULL;
  setenv("PATH", tmpdir, 1); /* a folder without gnuplot */
  CHECK(plot(&r, "@/miss.svg", NULL, &d) == 3);
  if (old) setenv("PATH", old, 1);
  free(old);
  CHECK(diags_mention(&d, "gnuplot is needed for --plot; install it with: sudo apt-get install gnuplot-nox"));
  CHECK(exists("miss.dat") && exists("miss.gp") && !exists("miss.svg"));
  diag_free(&d);
  results_free(&r);
}

/* A gnuplot that fails: status 3, its message in the diagnostics, no picture and no temporary
 * file left. */
static void test_failing_gnuplot(void) {
  mp_results r;
  results_init(&r, NULL);
  vec_push(r.tables, tr_table(1, 0));
  mp_diags d;
  diag_init(&d);
  char *fake = at("gnuplot");
  FILE *f = fopen(fake, "w");
  CHECK(f != NULL);
  if (!f) return;
  fputs("#!/bin/sh\necho 'line 7: undefined variable: oops' >&2\nexit 1\n", f);
  fclose(f);
  chmod(fake, 0755);
  free(fake);
  char *old = getenv("PATH") ? xstrdup(getenv("PATH")) : NULL;
  setenv("PATH", tmpdir, 1);
  CHECK(plot(&r, "@/fails.svg", NULL, &d) == 3);
  if (old) setenv("PATH", old, 1);
  free(old);
  CHECK(diags_mention(&d, "gnuplot exited with status 1") && diags_mention(&d, "undefined variable: oops"));
  CHECK(!exists("fails.svg") && exists("fails.gp") && exists("fails.dat"));
  DIR *dir = opendir(tmpdir);
  int tmpfiles = 0;
  struct dirent *e;
  while (dir && (e = readdir(dir)))
    if (strstr(e->d_name, ".tmp")) tmpfiles++;
  if (dir) closedir(dir);
  CHECK(tmpfiles == 0);
  diag_free(&d);
  results_free(&r);
}

/* ---- the progress line ------------------------------------------------------------------------- */

static void test_progress(void) {
  progress *off = progress_new(0);
  CHECK(off != NULL);
  progress_update(off, 1, 0, 2, 10, 0); /* disabled: nothing, no crash */
  progress_free(off);
  progress_update(NULL, 1, 0, 2, 10, 0);
  progress_done(NULL);
  progress_free(NULL);

  FILE *f = tmpfile();
  CHECK(f != NULL);
  if (!f) return;
  progress *p = progress_new_stream(f, 0, 0);
  progress_update(p, 0.5, 0, 2, 120, 1);
  progress_update(p, 2, 0, 2, 1234, 3);
  progress_done(p);
  progress_free(p);
  long n = ftell(f);
  rewind(f);
  char buf[1024] = {0};
  size_t got = fread(buf, 1, sizeof buf - 1, f);
  CHECK(got == (size_t)n);
  CHECK(strstr(buf, "t = 0.5") && strstr(buf, " 25.0%") && strstr(buf, "120 steps") && strstr(buf, "1 event\r"));
  CHECK(strstr(buf, "100.0%") && strstr(buf, "1234 steps") && strstr(buf, "3 events"));
  /* erased at the end: the last characters are spaces then a carriage return */
  CHECK(got > 2 && buf[got - 1] == '\r' && buf[got - 2] == ' ');
  fclose(f);

  /* within the start delay nothing is shown */
  f = tmpfile();
  p = progress_new_stream(f, 60, 0);
  progress_update(p, 1, 0, 2, 10, 0);
  progress_done(p);
  progress_free(p);
  CHECK(f && ftell(f) == 0);
  if (f) fclose(f);
}

int main(void) {
  const char *td = getenv("TMPDIR");
  snprintf(tmpdir, sizeof tmpdir, "%s/mpsim-test-plot.XXXXXX", td && *td ? td : "/tmp");
  if (!mkdtemp(tmpdir)) {
    perror("mkdtemp");
    return 1;
  }
  have_gnuplot = system("command -v gnuplot >/dev/null 2>&1") == 0;
  test_progress();
  test_missing_gnuplot();
  clear_dir();
  test_failing_gnuplot();
  clear_dir();
  if (have_gnuplot) {
    test_transient();
    test_sweep();
    test_bode();
    clear_dir();
    test_pz();
    clear_dir();
    test_formats();
    clear_dir();
    test_default_target();
    test_errors();
  } else {
    printf("test_plot: gnuplot is not installed: the plots themselves are not tested\n");
  }
  clear_dir();
  rmdir(tmpdir);
  return test_summary("test_plot");
}
