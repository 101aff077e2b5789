/* diag.c — sources and diagnostics (see diag.h). */
#include "diag.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

void diag_init(mp_diags *d) { memset(d, 0, sizeof *d); }

void diag_free(mp_diags *d) {
  for (int i = 0; i < d->list.n; i++) free(d->list.v[i].msg);
  vec_free(d->list);
  for (int i = 0; i < d->sources.n; i++) {
    free(d->sources.v[i]->name);
    free(d->sources.v[i]->text);
    free(d->sources.v[i]);
  }
  vec_free(d->sources);
  memset(d, 0, sizeof *d);
}

mp_source *diag_add_source(mp_diags *d, const char *name, const char *text, size_t len) {
  mp_source *s = xcalloc(1, sizeof *s);
  s->name = xstrdup(name);
  s->text = xmalloc(len + 1);
  memcpy(s->text, text, len);
  s->text[len] = 0;
  s->len = len;
  vec_push(d->sources, s);
  return s;
}

mp_source *diag_read_source(mp_diags *d, const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  strbuf b = {0};
  char chunk[65536];
  size_t n;
  while ((n = fread(chunk, 1, sizeof chunk, f)) > 0) sb_putn(&b, chunk, n);
  int err = ferror(f);
  fclose(f);
  if (err) {
    sb_free(&b);
    errno = EIO;
    return NULL;
  }
  mp_source *s = xcalloc(1, sizeof *s);
  s->name = xstrdup(path);
  s->len = b.len;
  s->text = b.s ? sb_take(&b) : xstrdup("");
  vec_push(d->sources, s);
  return s;
}

int diag_full(const mp_diags *d) { return d->nerrors >= DIAG_MAX_ERRORS; }

void diag_vadd(mp_diags *d, int severity, mp_loc loc, const char *fmt, va_list ap) {
  if (severity == DIAG_ERROR) {
    if (d->nerrors >= DIAG_MAX_ERRORS) {
      d->suppressed++;
      return;
    }
    d->nerrors++;
  } else if (severity == DIAG_WARNING) {
    d->nwarnings++;
  }
  strbuf b = {0};
  sb_vprintf(&b, fmt, ap);
  mp_diag g = {severity, loc, sb_take(&b)};
  vec_push(d->list, g);
}

#define DIAG_FN(fn, sev)                                 \
  void fn(mp_diags *d, mp_loc loc, const char *fmt, ...) { \
    va_list ap;                                          \
    va_start(ap, fmt);                                   \
    diag_vadd(d, sev, loc, fmt, ap);                     \
    va_end(ap);                                          \
  }
DIAG_FN(diag_error, DIAG_ERROR)
DIAG_FN(diag_warning, DIAG_WARNING)
DIAG_FN(diag_note, DIAG_NOTE)

/* The text of line `line` of src (without its newline). */
static const char *line_start(const mp_source *src, int line, size_t *len) {
  const char *p = src->text, *end = src->text + src->len;
  for (int l = 1; l < line && p < end; p++)
    if (*p == '\n') l++;
  const char *q = p;
  while (q < end && *q != '\n' && *q != '\r') q++;
  *len = (size_t)(q - p);
  return p;
}

static void print_one(const mp_diag *g, FILE *f) {
  static const char *kinds[] = {"error", "warning", "note"};
  if (g->loc.src && g->loc.line > 0)
    fprintf(f, "%s:%d:%d: %s: %s\n", g->loc.src->name, g->loc.line, g->loc.col, kinds[g->severity],
            g->msg);
  else if (g->loc.src)
    fprintf(f, "%s: %s: %s\n", g->loc.src->name, kinds[g->severity], g->msg);
  else
    fprintf(f, "mpsim: %s: %s\n", kinds[g->severity], g->msg);
  if (!g->loc.src || g->loc.line <= 0) return;
  size_t len;
  const char *text = line_start(g->loc.src, g->loc.line, &len);
  if (len > 240) len = 240;
  fprintf(f, "  %.*s\n  ", (int)len, text);
  for (int i = 1; i < g->loc.col && (size_t)(i - 1) < len; i++) fputc(text[i - 1] == '\t' ? '\t' : ' ', f);
  fputs("^\n", f);
}

int diag_print_from(const mp_diags *d, int from, FILE *f) {
  for (int i = from; i < d->list.n; i++) print_one(&d->list.v[i], f);
  return d->list.n;
}

void diag_print(const mp_diags *d, FILE *f) {
  for (int i = 0; i < d->list.n; i++) print_one(&d->list.v[i], f);
  if (d->suppressed)
    fprintf(f, "mpsim: %d more error%s not shown (the first %d are above)\n", d->suppressed,
            d->suppressed == 1 ? "" : "s", DIAG_MAX_ERRORS);
}
