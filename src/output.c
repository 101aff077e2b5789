/* output.c — the result tables (results.h) and their writers: the console table, one CSV per
 * analysis, the JSON summary and the classic DYNAST .O file (analyses.md section 4).
 *
 * Every file goes to a temporary name in its destination folder and is renamed over the target
 * only once it is complete, so a reader (the case checker, a plotting script) never sees half a
 * file; on any error the temporary file is removed and errno tells why.
 */
#include "results.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- tables ---------------------------------------------------------------------------------- */

/* kind is kept as given: callers pass string literals ("tr", "dc", ...). */
mp_table *table_new(int section, const char *kind, const char *label) {
  mp_table *t = xcalloc(1, sizeof *t);
  t->section = section;
  t->kind = kind;
  t->label = label ? xstrdup(label) : NULL;
  return t;
}

void table_add_col(mp_table *t, const char *text, const char *unit) {
  mp_column c = {xstrdup(text ? text : ""), unit && *unit ? xstrdup(unit) : NULL};
  vec_push(t->cols, c);
}

void table_add_row(mp_table *t, const double *row) {
  for (int i = 0; i < t->cols.n; i++) vec_push(t->data, row[i]);
}

int table_rows(const mp_table *t) { return t->cols.n ? t->data.n / t->cols.n : 0; }

void table_free(mp_table *t) {
  if (!t) return;
  for (int i = 0; i < t->cols.n; i++) {
    free(t->cols.v[i].text);
    free(t->cols.v[i].unit);
  }
  vec_free(t->cols);
  vec_free(t->data);
  vec_free(t->event_times);
  for (int i = 0; i < t->slides.n; i++) free(t->slides.v[i].text);
  vec_free(t->slides);
  free(t->label);
  free(t->message);
  free(t);
}

/* Frees what r owns (strings, parameters, tables) but not r itself, which callers may keep on
 * the stack or inside another struct; r is left empty and reusable. */
void results_free(mp_results *r) {
  if (!r) return;
  for (int i = 0; i < r->params.n; i++) {
    free(r->params.v[i].name);
    free(r->params.v[i].unit);
    free(r->params.v[i].desc);
  }
  vec_free(r->params);
  for (int i = 0; i < r->tables.n; i++) table_free(r->tables.v[i]);
  vec_free(r->tables);
  free(r->title);
  free(r->stem);
  r->title = r->stem = NULL;
}

/* ---- formatting helpers ---------------------------------------------------------------------- */

/* %.*g, but with fixed spellings of the non-finite values: glibc would write "-nan" for a NaN
 * with the sign bit set, which means nothing to a reader. */
/* %.*g without printf: the tables of a long transient are mostly numbers, and glibc's correctly
 * rounded conversion costs thousands of instructions a number. The value is scaled to a prec-digit
 * integer with one multiplication (exact to an ulp or two, so the last digit may differ from
 * printf's where the value sits on a rounding boundary) and laid out as %g does. Values far
 * outside the double range of the power table fall back to snprintf. */
void out_fmt_g(char *buf, size_t size, int prec, double v) {
  static const double p10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                               1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  if (size < 32) {
    snprintf(buf, size, "%.*g", prec, v);
    return;
  }
  if (isnan(v) || isinf(v) || v == 0) {
    strcpy(buf, isnan(v) ? "nan" : isinf(v) ? (v > 0 ? "inf" : "-inf") : signbit(v) ? "-0" : "0");
    return;
  }
  double a = fabs(v);
  /* the decimal exponent from the binary one: a >= 2^(e2-1), so this is the true one or one
   * low (then a * 10^k has a digit too many, and the exponent is raised before rounding, so
   * the digits are rounded once). e2 as frexp gives it, read off the bits when a is normal. */
  uint64_t bits;
  memcpy(&bits, &a, sizeof bits);
  int e2, be = (int)(bits >> 52) & 0x7ff;
  if (be)
    e2 = be - 1022;
  else
    frexp(a, &e2);
  double ex = (e2 - 1) * 0.30102999566398120;
  int e = (int)ex;
  if (ex < e) e--; /* floor */
  int k = prec - 1 - e; /* a * 10^k has prec digits before the point */
  if (prec < 1 || prec > 15 || k > 44 || k < -43) {
    snprintf(buf, size, "%.*g", prec, v);
    return;
  }
  double top_d = p10[prec];
  double m = k >= 0 ? (k <= 22 ? a * p10[k] : a * p10[22] * p10[k - 22]) : (-k <= 22 ? a / p10[-k] : a / p10[22] / p10[-k - 22]);
  if (m + 0.5 >= top_d) {
    e++;
    k--;
    m = k >= 0 ? (k <= 22 ? a * p10[k] : a * p10[22] * p10[k - 22]) : (-k <= 22 ? a / p10[-k] : a / p10[22] / p10[-k - 22]);
  }
  unsigned long long q = (unsigned long long)(m + 0.5);
  unsigned long long top = (unsigned long long)top_d;
  if (q >= top) { /* 9.99...95 rounded up to a new digit: q == top exactly */
    q /= 10;
    e++;
  }
  static const char two[] = "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
                            "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
                            "8081828384858687888990919293949596979899";
  char dig[24];
  int left = prec;
  for (; left >= 2; left -= 2) { /* two digits a division */
    unsigned r = (unsigned)(q % 100);
    q /= 100;
    dig[left - 1] = two[2 * r + 1];
    dig[left - 2] = two[2 * r];
  }
  if (left == 1) dig[0] = (char)('0' + (int)q);
  int nd = prec;
  while (nd > 1 && dig[nd - 1] == '0') nd--;
  char *o = buf;
  if (v < 0) *o++ = '-';
  if (e < -4 || e >= prec) {
    *o++ = dig[0];
    if (nd > 1) {
      *o++ = '.';
      for (int i = 1; i < nd; i++) *o++ = dig[i];
    }
    int ae = e < 0 ? -e : e;
    *o++ = 'e';
    *o++ = e < 0 ? '-' : '+';
    if (ae >= 100) *o++ = (char)('0' + ae / 100);
    *o++ = (char)('0' + ae / 10 % 10);
    *o++ = (char)('0' + ae % 10);
    *o = 0;
    return;
  }
  if (e >= 0) {
    for (int i = 0; i <= e; i++) *o++ = i < nd ? dig[i] : '0';
    if (nd > e + 1) {
      *o++ = '.';
      for (int i = e + 1; i < nd; i++) *o++ = dig[i];
    }
  } else {
    *o++ = '0';
    *o++ = '.';
    for (int i = 0; i < -e - 1; i++) *o++ = '0';
    for (int i = 0; i < nd; i++) *o++ = dig[i];
  }
  *o = 0;
}

/* "text [unit]", or the bare text when the unit is unknown. */
static void header_text(strbuf *b, const mp_column *c) {
  sb_puts(b, c->text);
  if (c->unit) sb_printf(b, " [%s]", c->unit);
}

/* Display width of UTF-8 text: one per code point, so units like "°" still line up. */
static int text_width(const char *s) {
  int w = 0;
  for (; *s; s++)
    if (((unsigned char)*s & 0xC0) != 0x80) w++;
  return w;
}

/* The CSV file name of a table, without folder: the JSON summary names it too. */
static char *csv_name(const mp_results *r, const mp_table *t) {
  strbuf b = {0};
  sb_printf(&b, "%s.%d.%s.csv", r->stem, t->section, t->kind);
  return sb_take(&b);
}

/* ---- atomic files ---------------------------------------------------------------------------- */

typedef struct out_file {
  FILE *f;
  char *tmp, *final;
} out_file;

/* Creates DIR/.NAME.tmpXXXXXX; the leading dot keeps it out of globs like *.csv meanwhile. */
static int of_open(out_file *o, const char *dir, const char *name) {
  strbuf b = {0};
  sb_printf(&b, ".%s.tmpXXXXXX", name);
  o->final = path_join(dir, name);
  o->tmp = path_join(dir, sb_str(&b));
  sb_free(&b);
  o->f = NULL;
  int fd = mkstemp(o->tmp);
  if (fd >= 0) {
    /* mkstemp makes the file 0600; a result file should be as readable as any other the user
     * creates. umask can only be read by setting it, so set it back at once. */
    mode_t mask = umask(0);
    umask(mask);
    fchmod(fd, 0666 & ~mask);
    o->f = fdopen(fd, "w");
    if (!o->f) {
      int err = errno;
      close(fd);
      unlink(o->tmp);
      errno = err;
    }
  }
  if (!o->f) {
    int err = errno;
    free(o->tmp);
    free(o->final);
    errno = err;
    return -1;
  }
  /* cleared so that of_close can tell which error a failed write left behind */
  errno = 0;
  return 0;
}

/* Closes the temporary file and renames it over the target, or removes it when anything went
 * wrong. Returns 0, or -1 with errno set. */
static int of_close(out_file *o, char **path_out) {
  int err = 0;
  if (ferror(o->f)) err = errno ? errno : EIO;
  if (fclose(o->f) != 0 && !err) err = errno ? errno : EIO;
  if (!err && file_commit(o->tmp, o->final) != 0) err = errno;
  if (err) unlink(o->tmp);
  free(o->tmp);
  if (err || !path_out)
    free(o->final);
  else
    *path_out = o->final;
  errno = err;
  return err ? -1 : 0;
}

/* ---- console --------------------------------------------------------------------------------- */

static void print_heading(FILE *f, const mp_results *r, const mp_table *t) {
  if (r && r->title && *r->title) fprintf(f, "%s — ", r->title);
  fprintf(f, "%d. %s", t->section, t->label ? t->label : t->kind);
  if (t->failed) {
    fputs(" — stopped early", f);
    if (t->message) fprintf(f, ": %s", t->message);
  }
  fputc('\n', f);
}

/* Writes s right-aligned in w display columns, preceded by the column gap unless first. */
/* Appends s right-aligned in w columns (two spaces before every column but the first). */
static void put_cell(strbuf *line, const char *s, int w, int first) {
  static const char spaces[] = "                                ";
  int pad = w - text_width(s) + (first ? 0 : 2);
  for (; pad > 0; pad -= 32) sb_putn(line, spaces, pad < 32 ? (size_t)pad : 32);
  sb_puts(line, s);
}

void out_print_table(FILE *f, const mp_results *r, const mp_table *t) {
  print_heading(f, r, t);
  int nc = t->cols.n, nr = table_rows(t);
  if (nc == 0 || nr == 0) {
    fputs("(no rows)\n", f);
    return;
  }
  /* every number formatted once; the widest of header and numbers sizes a column */
  enum { CELL = 32 };
  int *w = xcalloc((size_t)nc, sizeof *w);
  char **head = xcalloc((size_t)nc, sizeof *head);
  char *cells = xmalloc((size_t)nr * (size_t)nc * CELL);
  for (int j = 0; j < nc; j++) {
    strbuf b = {0};
    header_text(&b, &t->cols.v[j]);
    head[j] = sb_take(&b);
    w[j] = text_width(head[j]);
  }
  for (size_t i = 0; i < (size_t)nr; i++)
    for (int j = 0; j < nc; j++) {
      char *num = cells + (i * (size_t)nc + (size_t)j) * CELL;
      out_fmt_g(num, CELL, 6, t->data.v[i * (size_t)nc + (size_t)j]);
      int len = (int)strlen(num);
      if (len > w[j]) w[j] = len;
    }
  strbuf line = {0};
  for (int j = 0; j < nc; j++) put_cell(&line, head[j], w[j], j == 0);
  sb_putc(&line, '\n');
  fwrite(line.s, 1, line.len, f);
  for (size_t i = 0; i < (size_t)nr; i++) {
    line.len = 0;
    for (int j = 0; j < nc; j++) put_cell(&line, cells + (i * (size_t)nc + (size_t)j) * CELL, w[j], j == 0);
    sb_putc(&line, '\n');
    fwrite(line.s, 1, line.len, f);
  }
  sb_free(&line);
  for (int j = 0; j < nc; j++) free(head[j]);
  free(cells);
  free(head);
  free(w);
}

/* ---- CSV ------------------------------------------------------------------------------------- */

/* RFC 4180: a field holding a separator, quote or line break is quoted, quotes doubled. A field
 * starting with '#' is quoted too, since readers (the case checker) skip lines starting so. */
static void csv_field(FILE *f, const char *s) {
  if (!strpbrk(s, ",\"\r\n") && s[0] != '#') {
    fputs(s, f);
    return;
  }
  fputc('"', f);
  for (; *s; s++) {
    if (*s == '"') fputc('"', f);
    fputc(*s, f);
  }
  fputc('"', f);
}

static void csv_body(FILE *f, const mp_table *t) {
  int nc = t->cols.n, nr = table_rows(t);
  if (nc == 0) return;
  strbuf b = {0};
  for (int j = 0; j < nc; j++) {
    b.len = 0;
    header_text(&b, &t->cols.v[j]);
    if (j) fputc(',', f);
    csv_field(f, sb_str(&b));
  }
  fputc('\n', f);
  sb_free(&b);
  char num[40];
  /* the Fourier table's last row is the THD: "thd" in the h column, nothing where NaN stands */
  int four = strcmp(t->kind, "four") == 0, hcol = -1;
  for (int j = 0; four && j < nc; j++)
    if (strcmp(t->cols.v[j].text, "h") == 0) hcol = j;
  strbuf line = {0}; /* a row is written at once */
  for (int i = 0; i < nr; i++) {
    line.len = 0;
    for (int j = 0; j < nc; j++) {
      double v = t->data.v[(size_t)i * nc + j];
      if (four && isnan(v)) snprintf(num, sizeof num, "%s", j == hcol ? "thd" : "");
      else out_fmt_g(num, sizeof num, 12, v);
      if (j) sb_putc(&line, ',');
      sb_puts(&line, num);
    }
    sb_putc(&line, '\n');
    fwrite(sb_str(&line), 1, line.len, f);
  }
  sb_free(&line);
}

int out_write_csv(const char *dir, const mp_results *r, const mp_table *t, char **path_out) {
  if (path_out) *path_out = NULL;
  char *name = csv_name(r, t);
  out_file o;
  int st = of_open(&o, dir, name);
  free(name);
  if (st) return -1;
  csv_body(o.f, t);
  return of_close(&o, path_out);
}

/* ---- JSON ------------------------------------------------------------------------------------ */

/* Length of the valid UTF-8 sequence at p (2 to 4), or 1 for ASCII and for a byte that does not
 * start one (overlong forms and surrogates included). The NUL terminator fails every
 * continuation test, so this never reads past the string. */
static size_t utf8_len(const unsigned char *p) {
  unsigned c = p[0], lo = 0x80, hi = 0xBF;
  size_t n;
  if (c >= 0xC2 && c <= 0xDF) {
    n = 2;
  } else if (c >= 0xE0 && c <= 0xEF) {
    n = 3;
    if (c == 0xE0) lo = 0xA0;
    if (c == 0xED) hi = 0x9F;
  } else if (c >= 0xF0 && c <= 0xF4) {
    n = 4;
    if (c == 0xF0) lo = 0x90;
    if (c == 0xF4) hi = 0x8F;
  } else {
    return 1;
  }
  if (p[1] < lo || p[1] > hi) return 1;
  for (size_t i = 2; i < n; i++)
    if ((p[i] & 0xC0) != 0x80) return 1;
  return n;
}

/* A JSON string, or null for NULL. JSON must be UTF-8, but problem files from the course may be
 * in Latin-1: a byte that is not part of valid UTF-8 is read as the Latin-1 character. */
static void json_str(FILE *f, const char *s) {
  if (!s) {
    fputs("null", f);
    return;
  }
  fputc('"', f);
  const unsigned char *p = (const unsigned char *)s;
  while (*p) {
    size_t n = utf8_len(p);
    if (n > 1) {
      fwrite(p, 1, n, f);
      p += n;
      continue;
    }
    unsigned c = *p++;
    if (c == '"' || c == '\\')
      fprintf(f, "\\%c", (int)c);
    else if (c < 0x20 || c >= 0x80)
      fprintf(f, "\\u%04x", c);
    else
      fputc((int)c, f);
  }
  fputc('"', f);
}

/* The shortest form that reads back as the same double (JSON has no NaN or infinity). */
static void json_num(FILE *f, double v) {
  char b[40];
  if (!isfinite(v)) {
    fputs("null", f);
    return;
  }
  fmt_num(b, sizeof b, v);
  fputs(b, f);
}

static void json_params(FILE *f, const mp_results *r) {
  fputs("  \"parameters\": [", f);
  for (int i = 0; i < r->params.n; i++) {
    const mp_param_info *p = &r->params.v[i];
    fputs(i ? ",\n    {\"name\": " : "\n    {\"name\": ", f);
    json_str(f, p->name);
    fputs(", \"value\": ", f);
    json_num(f, p->value);
    fputs(", \"unit\": ", f);
    json_str(f, p->unit);
    fputs(", \"description\": ", f);
    json_str(f, p->desc);
    fputc('}', f);
  }
  fputs(r->params.n ? "\n  ],\n" : "],\n", f);
}

/* The times of the events, the first 10,000 of them. */
static void json_events(FILE *f, const mp_table *t) {
  fputs("      \"event_times\": [", f);
  for (int i = 0; i < t->event_times.n && i < 10000; i++) {
    if (i) fputs(", ", f);
    json_num(f, t->event_times.v[i]);
  }
  fputs("],\n", f);
  if (!t->slides.n) return;
  /* the sliding modes followed, the first 10,000 (only when there are any) */
  fputs("      \"sliding_modes\": [", f);
  for (int i = 0; i < t->slides.n && i < 10000; i++) {
    fputs(i ? ", {\"expression\": " : "{\"expression\": ", f);
    json_str(f, t->slides.v[i].text);
    fputs(", \"from\": ", f);
    json_num(f, t->slides.v[i].from);
    fputs(", \"to\": ", f);
    json_num(f, t->slides.v[i].to);
    if (t->slides.v[i].swept) { /* which run of a SWEEP: the value of the swept parameter */
      fputs(", \"sweep_value\": ", f);
      json_num(f, t->slides.v[i].sweep_value);
    }
    fputc('}', f);
  }
  fputs("],\n", f);
}

static void json_stats(FILE *f, const mp_stats *s) {
  fprintf(f,
          "      \"statistics\": {\"steps\": %ld, \"rejected_steps\": %ld, \"newton_iterations\": %ld, "
          "\"lu_factorisations\": %ld, \"residual_evaluations\": %ld, \"events\": %ld, "
          "\"wall_time_s\": ",
          s->steps, s->rejected, s->newton_iters, s->factorizations, s->residuals, s->events);
  json_num(f, s->wall_seconds);
  fputs("}\n", f);
}

static void json_table(FILE *f, const mp_results *r, const mp_table *t) {
  fprintf(f, "    {\n      \"section\": %d,\n      \"kind\": ", t->section);
  json_str(f, t->kind);
  fputs(",\n      \"label\": ", f);
  json_str(f, t->label);
  char *name = csv_name(r, t);
  fputs(",\n      \"file\": ", f);
  json_str(f, name);
  free(name);
  /* columns are the item texts (what a reader looks up), their units alongside */
  fputs(",\n      \"columns\": [", f);
  for (int j = 0; j < t->cols.n; j++) {
    if (j) fputs(", ", f);
    json_str(f, t->cols.v[j].text);
  }
  fputs("],\n      \"units\": [", f);
  for (int j = 0; j < t->cols.n; j++) {
    if (j) fputs(", ", f);
    json_str(f, t->cols.v[j].unit);
  }
  fprintf(f, "],\n      \"rows\": %d,\n      \"failed\": %s,\n      \"message\": ", table_rows(t),
          t->failed ? "true" : "false");
  json_str(f, t->message);
  fputs(",\n", f);
  json_events(f, t);
  json_stats(f, &t->stats);
  fputs("    }", f);
}

int out_write_json(const char *dir, const mp_results *r, char **path_out) {
  if (path_out) *path_out = NULL;
  strbuf b = {0};
  sb_printf(&b, "%s.json", r->stem);
  out_file o;
  int st = of_open(&o, dir, sb_str(&b));
  sb_free(&b);
  if (st) return -1;
  FILE *f = o.f;
  fputs("{\n  \"title\": ", f);
  json_str(f, r->title);
  fputs(",\n  \"file_stem\": ", f);
  json_str(f, r->stem);
  fputs(",\n", f);
  json_params(f, r);
  fputs("  \"analyses\": [", f);
  for (int i = 0; i < r->tables.n; i++) {
    fputs(i ? ",\n" : "\n", f);
    json_table(f, r, r->tables.v[i]);
  }
  fputs(r->tables.n ? "\n  ]\n}\n" : "]\n}\n", f);
  return of_close(&o, path_out);
}

/* ---- DYNAST .O ------------------------------------------------------------------------------- */

enum { DYNAST_WIDTH = 14 }; /* " 3.500000E+000": sign or space, 8 mantissa chars, E, 4 */

/* v as DYNAST writes it: " 3.500000E+000", "-9.810000E-001". printf's %E gives at least two
 * exponent digits, so the exponent is taken from its output (after rounding, 9.9999999 ->
 * 1.000000E+001) and rewritten with three. buf holds at least 32 chars. */
static void fmt_dynast(double v, char *buf) {
  if (!isfinite(v)) {
    snprintf(buf, 32, "%*s", DYNAST_WIDTH, isnan(v) ? "nan" : v > 0 ? "inf" : "-inf");
    return;
  }
  if (v == 0) v = 0; /* -0 prints as 0: a sign only for negative numbers */
  char tmp[32];
  snprintf(tmp, sizeof tmp, "%.6E", v);
  const char *e = strchr(tmp, 'E');
  size_t m = (size_t)(e - tmp); /* "-9.810000": at most 9 chars */
  char *o = buf;
  if (v >= 0) *o++ = ' ';
  memcpy(o, tmp, m);
  snprintf(o + m, 16, "E%+04d", atoi(e + 1));
}

/* The title goes on one line: the file is read line by line. */
static void dynast_title(FILE *f, const mp_results *r) {
  const char *s = r->title && *r->title ? r->title : r->stem;
  for (; *s; s++) fputc(*s == '\n' || *s == '\r' ? ' ' : *s, f);
  fputc('\n', f);
}

static void dynast_table(FILE *f, const mp_table *t) {
  int nc = t->cols.n, nr = table_rows(t);
  if (nc == 0) return;
  /* header texts right-aligned over their numbers, so the file reads as a table */
  for (int j = 0; j < nc; j++) {
    const char *s = t->cols.v[j].text;
    int pad = DYNAST_WIDTH - text_width(s);
    fprintf(f, "%s%*s%s", j ? " " : "", pad > 0 ? pad : 0, "", s);
  }
  fputc('\n', f);
  char num[32];
  for (int i = 0; i < nr; i++) {
    for (int j = 0; j < nc; j++) {
      fmt_dynast(t->data.v[(size_t)i * nc + j], num);
      if (j) fputc(' ', f);
      fputs(num, f);
    }
    fputc('\n', f);
  }
}

int out_write_dynast(const char *dir, const mp_results *r, char **path_out) {
  if (path_out) *path_out = NULL;
  strbuf b = {0};
  sb_printf(&b, "%s.O", r->stem);
  out_file o;
  int st = of_open(&o, dir, sb_str(&b));
  sb_free(&b);
  if (st) return -1;
  dynast_title(o.f, r);
  for (int i = 0; i < r->tables.n; i++) dynast_table(o.f, r->tables.v[i]);
  return of_close(&o, path_out);
}
