/* test_output.c — unit tests of the result writers (src/output.c): the exact text of the CSV
 * (RFC 4180 quoting, %.12g numbers, event rows), the JSON summary (keys, escaping, null for
 * non-finite numbers), the DYNAST .O file (the 3.500000E+000 form) and the console table
 * (aligned columns); also that a write leaves no temporary file behind, and that a failed write
 * (missing folder, target in the way, file size limit) returns -1 with errno and leaves nothing.
 */
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include "results.h"
#include "test.h"

/* ---- helpers ----------------------------------------------------------------------------------- */

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  strbuf b = {0};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) sb_putn(&b, buf, n);
  fclose(f);
  return sb_take(&b);
}

static char *join(const char *dir, const char *name) {
  strbuf b = {0};
  sb_printf(&b, "%s/%s", dir, name);
  return sb_take(&b);
}

/* Number of entries in dir (without . and ..); *hidden gets those starting with '.', which is
 * how the writers name their temporary files. */
static int count_entries(const char *dir, int *hidden) {
  DIR *d = opendir(dir);
  int n = 0;
  *hidden = 0;
  if (!d) return -1;
  struct dirent *e;
  while ((e = readdir(d))) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    n++;
    if (e->d_name[0] == '.') (*hidden)++;
  }
  closedir(d);
  return n;
}

static void remove_all(const char *dir) {
  DIR *d = opendir(dir);
  if (!d) return;
  struct dirent *e;
  while ((e = readdir(d))) {
    if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")) continue;
    char *p = join(dir, e->d_name);
    if (remove(p) != 0) rmdir(p);
    free(p);
  }
  closedir(d);
  rmdir(dir);
}

/* Line k (0-based) of text, copied into a static buffer; NULL past the end. */
static const char *line_of(const char *text, int k) {
  static char buf[1024];
  const char *p = text;
  for (int i = 0; i < k; i++) {
    p = strchr(p, '\n');
    if (!p) return NULL;
    p++;
  }
  if (!*p) return NULL;
  size_t n = strcspn(p, "\n");
  if (n >= sizeof buf) n = sizeof buf - 1;
  memcpy(buf, p, n);
  buf[n] = 0;
  return buf;
}

static void add_param(mp_results *r, const char *name, double v, const char *unit, const char *desc) {
  mp_param_info p = {xstrdup(name), unit ? xstrdup(unit) : NULL, desc ? xstrdup(desc) : NULL, v};
  vec_push(r->params, p);
}

/* Two tables: a transient with units, a column text with a comma and quotes, NaN, infinities,
 * negative numbers, -0 and an event (two rows at t = 0.5); and a failed static analysis. */
static void build_results(mp_results *r) {
  memset(r, 0, sizeof *r);
  r->title = xstrdup("Ball \"A\" \\ test");
  r->stem = xstrdup("ball");
  add_param(r, "m", 2, "kg", "mass");
  /* control characters, a Latin-1 byte (e9) and valid UTF-8 (the degree sign) */
  add_param(r, "T0", 0.1, NULL, "line1\nline2\x01 caf\xe9 20\xc2\xb0" "C");

  mp_table *t = table_new(1, "tr", "transient analysis");
  table_add_col(t, "time", "s");
  table_add_col(t, "yA", "m");
  table_add_col(t, "F,\"x\"", "N");
  table_add_col(t, "v", NULL);
  double rows[4][4] = {{0, 0, 1.0 / 3, 3.5},
                       {0.5, -0.981, NAN, 1e-100},
                       {0.5, 12345.678, INFINITY, -INFINITY},
                       {1, -0.0, 0, 2.5e-7}};
  for (int i = 0; i < 4; i++) table_add_row(t, rows[i]);
  t->stats = (mp_stats){.steps = 42, .rejected = 3, .newton_iters = 97, .factorizations = 11,
                        .residuals = 150, .events = 1, .wall_seconds = 0.25};
  /* two sliding phases of two runs of a SWEEP, the second lasting to the end */
  mp_slide sl1 = {xstrdup("sgn(v)"), 0.25, 0.5, 1, 2.5}, sl2 = {xstrdup("sgn(v)"), 0.75, NAN, 1, 4};
  vec_push(t->slides, sl1);
  vec_push(t->slides, sl2);
  vec_push(r->tables, t);

  t = table_new(2, "dc", "static analysis");
  table_add_col(t, "x", NULL);
  table_add_col(t, "y", "");
  table_add_row(t, (double[]){1.5, 2});
  t->failed = 1;
  t->message = xstrdup("no Newton convergence at \"A\"");
  t->stats.wall_seconds = NAN;
  vec_push(r->tables, t);
}

/* ---- tests ------------------------------------------------------------------------------------- */

static void test_tables(const mp_results *r) {
  CHECK(r->tables.n == 2);
  CHECK(table_rows(r->tables.v[0]) == 4);
  CHECK(table_rows(r->tables.v[1]) == 1);
  CHECK(r->tables.v[1]->cols.v[1].unit == NULL); /* an empty unit counts as unknown */
  mp_table *e = table_new(3, "tra", NULL);
  CHECK(table_rows(e) == 0);
  CHECK(e->label == NULL);
  mp_results tmp = {0};
  vec_push(tmp.tables, e);
  results_free(&tmp);
  CHECK(tmp.tables.n == 0 && tmp.title == NULL);
}

static void test_csv(const char *dir, const mp_results *r) {
  char *path = NULL;
  CHECK(out_write_csv(dir, r, r->tables.v[0], &path) == 0);
  char *want = join(dir, "ball.1.tr.csv");
  CHECK_STR(path, want);
  char *s = slurp(want);
  CHECK_STR(s,
            "time [s],yA [m],\"F,\"\"x\"\" [N]\",v\n"
            "0,0,0.333333333333,3.5\n"
            "0.5,-0.981,nan,1e-100\n"
            "0.5,12345.678,inf,-inf\n"
            "1,-0,0,2.5e-07\n");
  free(s);
  free(path);
  free(want);

  /* no path wanted; a second write replaces the file */
  CHECK(out_write_csv(dir, r, r->tables.v[1], NULL) == 0);
  CHECK(out_write_csv(dir, r, r->tables.v[1], NULL) == 0);
  want = join(dir, "ball.2.dc.csv");
  s = slurp(want);
  CHECK_STR(s, "x,y\n1.5,2\n");
  /* the file is as readable as the umask allows, not mkstemp's 0600 */
  struct stat st;
  mode_t mask = umask(0);
  umask(mask);
  CHECK(stat(want, &st) == 0 && (st.st_mode & 0777) == (0666 & ~mask));
  free(s);
  free(want);
}

static void test_json(const char *dir, const mp_results *r) {
  char *path = NULL;
  CHECK(out_write_json(dir, r, &path) == 0);
  char *want = join(dir, "ball.json");
  CHECK_STR(path, want);
  char *s = slurp(want);
  CHECK(s != NULL);
  if (!s) s = xstrdup("");
  CHECK(strstr(s, "\"title\": \"Ball \\\"A\\\" \\\\ test\"") != NULL);
  CHECK(strstr(s, "\"file_stem\": \"ball\"") != NULL);
  CHECK(strstr(s, "{\"name\": \"m\", \"value\": 2, \"unit\": \"kg\", \"description\": \"mass\"}") != NULL);
  CHECK(strstr(s, "{\"name\": \"T0\", \"value\": 0.1, \"unit\": null, \"description\": "
                  "\"line1\\u000aline2\\u0001 caf\\u00e9 20\xc2\xb0" "C\"}") != NULL);
  CHECK(strstr(s, "\"section\": 1,") != NULL);
  CHECK(strstr(s, "\"kind\": \"tr\",") != NULL);
  CHECK(strstr(s, "\"label\": \"transient analysis\",") != NULL);
  CHECK(strstr(s, "\"file\": \"ball.1.tr.csv\",") != NULL);
  CHECK(strstr(s, "\"columns\": [\"time\", \"yA\", \"F,\\\"x\\\"\", \"v\"],") != NULL);
  CHECK(strstr(s, "\"units\": [\"s\", \"m\", \"N\", null],") != NULL);
  CHECK(strstr(s, "\"rows\": 4,") != NULL);
  CHECK(strstr(s, "\"failed\": false,") != NULL);
  CHECK(strstr(s, "\"message\": null,") != NULL);
  CHECK(strstr(s, "\"statistics\": {\"steps\": 42, \"rejected_steps\": 3, \"newton_iterations\": 97, "
                  "\"lu_factorisations\": 11, \"residual_evaluations\": 150, \"events\": 1, "
                  "\"wall_time_s\": 0.25}") != NULL);
  CHECK(strstr(s, "\"sliding_modes\": [{\"expression\": \"sgn(v)\", \"from\": 0.25, \"to\": 0.5, "
                  "\"sweep_value\": 2.5}, {\"expression\": \"sgn(v)\", \"from\": 0.75, \"to\": null, "
                  "\"sweep_value\": 4}],") != NULL);
  CHECK(strstr(s, "\"section\": 2,") != NULL);
  CHECK(strstr(s, "\"file\": \"ball.2.dc.csv\",") != NULL);
  CHECK(strstr(s, "\"failed\": true,") != NULL);
  CHECK(strstr(s, "\"message\": \"no Newton convergence at \\\"A\\\"\",") != NULL);
  CHECK(strstr(s, "\"wall_time_s\": null}") != NULL);
  /* well formed enough: one object, balanced brackets outside strings, no raw control chars */
  CHECK(s[0] == '{' && strcmp(s + strlen(s) - 2, "}\n") == 0);
  int depth = 0, bad = 0, in_str = 0;
  for (const char *p = s; *p; p++) {
    if (in_str) {
      if (*p == '\\') p++;
      else if (*p == '"') in_str = 0;
      else if ((unsigned char)*p < 0x20) bad++;
    } else if (*p == '"') {
      in_str = 1;
    } else if (*p == '{' || *p == '[') {
      depth++;
    } else if (*p == '}' || *p == ']') {
      if (--depth < 0) bad++;
    }
  }
  CHECK(depth == 0 && bad == 0 && !in_str);
  free(s);
  free(path);
  free(want);
}

static void test_dynast(const char *dir, mp_results *r) {
  char *path = NULL;
  CHECK(out_write_dynast(dir, r, &path) == 0);
  char *want = join(dir, "ball.O");
  CHECK_STR(path, want);
  char *s = slurp(want);
  CHECK(s != NULL);
  if (!s) s = xstrdup("");
  CHECK_STR(line_of(s, 0), "Ball \"A\" \\ test");
  CHECK_STR(line_of(s, 1), "          time             yA          F,\"x\"              v");
  CHECK_STR(line_of(s, 2), " 0.000000E+000  0.000000E+000  3.333333E-001  3.500000E+000");
  CHECK_STR(line_of(s, 3), " 5.000000E-001 -9.810000E-001            nan  1.000000E-100");
  CHECK_STR(line_of(s, 4), " 5.000000E-001  1.234568E+004            inf           -inf");
  CHECK_STR(line_of(s, 5), " 1.000000E+000  0.000000E+000  0.000000E+000  2.500000E-007");
  CHECK_STR(line_of(s, 6), "             x              y");
  CHECK_STR(line_of(s, 7), " 1.500000E+000  2.000000E+000");
  CHECK(line_of(s, 8) == NULL);
  free(s);
  free(path);

  /* rounding that carries into the exponent, the extremes of the exponent, no title */
  mp_results q = {0};
  q.stem = xstrdup("q");
  mp_table *t = table_new(1, "tr", "transient analysis");
  table_add_col(t, "a", NULL);
  table_add_col(t, "b", NULL);
  table_add_col(t, "c", NULL);
  table_add_row(t, (double[]){9.9999999, -1.7976931348623157e308, 4.9e-324});
  table_add_row(t, (double[]){-0.5, 1e-5, 123456789});
  vec_push(q.tables, t);
  CHECK(out_write_dynast(dir, &q, NULL) == 0);
  free(want);
  want = join(dir, "q.O");
  s = slurp(want);
  CHECK_STR(s,
            "q\n"
            "             a              b              c\n"
            " 1.000000E+001 -1.797693E+308  4.940656E-324\n"
            "-5.000000E-001  1.000000E-005  1.234568E+008\n");
  free(s);
  remove(want);
  free(want);
  results_free(&q);
}

static void test_no_leftovers(const char *dir) {
  int hidden;
  CHECK(count_entries(dir, &hidden) == 4); /* ball.1.tr.csv ball.2.dc.csv ball.json ball.O */
  CHECK(hidden == 0);
}

static void test_failures(const char *dir, const mp_results *r) {
  /* a folder that does not exist: -1, ENOENT, nothing created */
  char *missing = join(dir, "nope");
  static char stale[] = "stale";
  char *path = stale; /* must be reset to NULL */
  errno = 0;
  CHECK(out_write_csv(missing, r, r->tables.v[0], &path) == -1);
  CHECK(errno == ENOENT);
  CHECK(path == NULL);
  errno = 0;
  CHECK(out_write_json(missing, r, NULL) == -1 && errno == ENOENT);
  errno = 0;
  CHECK(out_write_dynast(missing, r, NULL) == -1 && errno == ENOENT);
  struct stat st;
  CHECK(stat(missing, &st) != 0);
  free(missing);

  /* the target is a folder: the rename fails, the temporary file must go */
  char *sub = join(dir, "in_the_way");
  CHECK(mkdir(sub, 0777) == 0);
  mp_results w = {0};
  w.stem = xstrdup("in_the_way");
  w.title = NULL;
  mp_table *t = table_new(1, "tr", "transient analysis");
  table_add_col(t, "time", "s");
  table_add_row(t, (double[]){0});
  vec_push(w.tables, t);
  char *jpath = join(dir, "in_the_way.json");
  CHECK(mkdir(jpath, 0777) == 0);
  errno = 0;
  CHECK(out_write_json(dir, &w, NULL) == -1 && errno != 0);
  int hidden;
  CHECK(count_entries(dir, &hidden) == 6 && hidden == 0);
  rmdir(jpath);
  rmdir(sub);
  free(jpath);
  free(sub);

  /* a write that fails midway (file size limit): -1 with EFBIG, no temporary file left */
  for (int i = 1; i < 5000; i++) table_add_row(t, (double[]){i / 7.0});
  struct rlimit old, lim;
  void (*old_handler)(int) = signal(SIGXFSZ, SIG_IGN);
  if (getrlimit(RLIMIT_FSIZE, &old) == 0) {
    lim = old;
    lim.rlim_cur = 1000;
    if (setrlimit(RLIMIT_FSIZE, &lim) == 0) {
      errno = 0;
      int rc = out_write_csv(dir, &w, t, NULL);
      int err = errno;
      setrlimit(RLIMIT_FSIZE, &old);
      CHECK(rc == -1);
      CHECK(err == EFBIG);
      CHECK(count_entries(dir, &hidden) == 4 && hidden == 0);
    }
  }
  signal(SIGXFSZ, old_handler);
  results_free(&w);
}

/* Captures out_print_table in memory. */
static char *print_to_string(const mp_results *r, const mp_table *t) {
  char *buf = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&buf, &len);
  if (!f) return xstrdup("");
  out_print_table(f, r, t);
  fclose(f);
  return buf;
}

static void test_console(const mp_results *r) {
  char *s = print_to_string(r, r->tables.v[0]);
  CHECK_STR(line_of(s, 0), "Ball \"A\" \\ test — 1. transient analysis");
  CHECK_STR(line_of(s, 1), "time [s]   yA [m]  F,\"x\" [N]        v");
  CHECK_STR(line_of(s, 2), "       0        0   0.333333      3.5");
  CHECK_STR(line_of(s, 3), "     0.5   -0.981        nan   1e-100");
  CHECK_STR(line_of(s, 4), "     0.5  12345.7        inf     -inf");
  CHECK_STR(line_of(s, 5), "       1       -0          0  2.5e-07");
  CHECK(line_of(s, 6) == NULL);
  size_t hlen = strlen(line_of(s, 1));
  int aligned = 1;
  for (int k = 2; k < 6; k++) aligned &= strlen(line_of(s, k)) == hlen;
  CHECK(aligned);
  free(s);

  s = print_to_string(r, r->tables.v[1]);
  CHECK_STR(line_of(s, 0),
            "Ball \"A\" \\ test — 2. static analysis — stopped early: no Newton convergence at \"A\"");
  CHECK_STR(line_of(s, 1), "  x  y");
  CHECK_STR(line_of(s, 2), "1.5  2");
  free(s);

  /* no title, no columns; then columns but no rows; a unit with a non-ASCII character */
  mp_results q = {0};
  mp_table *t = table_new(3, "tra", "transfer function");
  s = print_to_string(&q, t);
  CHECK_STR(s, "3. transfer function\n(no rows)\n");
  free(s);
  table_add_col(t, "phi", "\xc2\xb0");
  table_add_col(t, "w", "rad/s");
  s = print_to_string(&q, t);
  CHECK_STR(s, "3. transfer function\n(no rows)\n");
  free(s);
  table_add_row(t, (double[]){-12.5, 100});
  s = print_to_string(&q, t);
  CHECK_STR(s, "3. transfer function\nphi [\xc2\xb0]  w [rad/s]\n  -12.5        100\n");
  free(s);
  vec_push(q.tables, t);
  results_free(&q);
}

/* out_fmt_g against printf's %.*g: random values over the whole range of the power table and
 * around rounding boundaries. The same text, or (documented) the last digit one off where the
 * value sits within a few ulps of a rounding boundary: the two then read back within one unit
 * of the last digit, and such cases stay rare. */
static void test_fmt_g(void) {
  unsigned long long st = 88172645463325252ULL;
  int bad = 0, off = 0, total = 0;
  const int precs[] = {6, 12};
  for (int pi = 0; pi < 2; pi++)
    for (int i = 0; i < 100000; i++) {
      st ^= st << 13, st ^= st >> 7, st ^= st << 17;
      double mant = (double)(st >> 11) / 9007199254740992.0; /* [0, 1) */
      int ex = (int)((st >> 3) % 80) - 40;
      double v = (1 + 9 * mant) * pow(10, ex);
      if (i % 7 == 0) v = -v;
      if (i % 11 == 0) v = round(v * 1000) / 1000; /* short decimals */
      if (i % 13 == 0) v = (double)(i % 1000) + 0.5;  /* ties */
      char a[40], b[40];
      out_fmt_g(a, sizeof a, precs[pi], v);
      snprintf(b, sizeof b, "%.*g", precs[pi], v);
      total++;
      if (strcmp(a, b) == 0) continue;
      double x = strtod(a, NULL), y = strtod(b, NULL);
      double unit = pow(10, floor(log10(fabs(y))) - (precs[pi] - 1));
      if (fabs(x - y) <= 1.0001 * unit)
        off++;
      else if (bad++ < 5)
        fprintf(stderr, "out_fmt_g(%.17g, %d) = %s, printf %s\n", v, precs[pi], a, b);
    }
  CHECK(bad == 0);
  CHECK(off * 1000 < total); /* under 0.1 %% */
  char z[40];
  out_fmt_g(z, sizeof z, 6, 0.0);
  CHECK(strcmp(z, "0") == 0);
  out_fmt_g(z, sizeof z, 6, 1e300);
  CHECK(strcmp(z, "1e+300") == 0);
  out_fmt_g(z, sizeof z, 6, 999999.6);
  CHECK(strcmp(z, "1e+06") == 0);
  out_fmt_g(z, sizeof z, 6, 0.000123456);
  CHECK(strcmp(z, "0.000123456") == 0);
}

/* fmt_num (JSON numbers: the shortest %.*g that reads back) against the definition, a search of
 * every precision from 1 up, on 200,000 values: random mantissas over 1e-40 .. 1e40, short
 * decimals, integers, halves, negatives, and the specials. */
static void test_fmt_num(void) {
  unsigned long long st = 2463534242ULL;
  int bad = 0;
  for (int i = 0; i < 200000; i++) {
    st ^= st << 13, st ^= st >> 7, st ^= st << 17;
    double mant = (double)(st >> 11) / 9007199254740992.0;
    int ex = (int)((st >> 3) % 80) - 40;
    double v = (1 + 9 * mant) * pow(10, ex);
    if (i % 3 == 0) v = round(v * 1000) / 1000;
    if (i % 5 == 0) v = (double)(st % 100000);
    if (i % 7 == 0) v = -v;
    if (i % 11 == 0) v = (double)(i % 1000) + 0.5;
    if (i == 1) v = 0.1 + 0.2;
    if (i == 2) v = INFINITY;
    if (i == 3) v = 1e300 * 10;
    char a[40], ref[40];
    fmt_num(a, sizeof a, v);
    int p = 1;
    for (; p < 17; p++) {
      snprintf(ref, sizeof ref, "%.*g", p, v);
      if (strtod(ref, NULL) == v) break;
    }
    snprintf(ref, sizeof ref, "%.*g", p, v);
    double av = fabs(v);
    if (strchr(ref, 'e') && av >= 1 && av < 1e15) {
      int digits = (int)floor(log10(av)) + 1;
      snprintf(ref, sizeof ref, "%.*g", digits > p ? digits : p, v);
    }
    if (strcmp(a, ref) != 0 && bad++ < 5) fprintf(stderr, "fmt_num(%.17g) = %s, shortest %s\n", v, a, ref);
  }
  CHECK(bad == 0);
  char z[40];
  fmt_num(z, sizeof z, 9.07);
  CHECK(strcmp(z, "9.07") == 0);
  fmt_num(z, sizeof z, 0.1 + 0.2);
  CHECK(strcmp(z, "0.30000000000000004") == 0);
  fmt_num(z, sizeof z, 890);
  CHECK(strcmp(z, "890") == 0);
}

int main(void) {
  test_fmt_g();
  test_fmt_num();
  char dir[] = "/tmp/mpsim-test-output.XXXXXX";
  if (!mkdtemp(dir)) {
    perror("mkdtemp");
    return 1;
  }
  mp_results r;
  build_results(&r);
  test_tables(&r);
  test_csv(dir, &r);
  test_json(dir, &r);
  test_dynast(dir, &r);
  test_no_leftovers(dir);
  test_failures(dir, &r);
  test_console(&r);
  results_free(&r);
  remove_all(dir);
  return test_summary("test_output");
}
