/* plot.c — `--plot` (analyses.md 4): turns result tables into gnuplot data files and scripts and
 * runs gnuplot on them; also the progress line of long transients.
 *
 * The work is split in three steps. spec_parse() reads SPEC into targets, items, pairs and
 * options. plan_*() decide, per table, what is drawn: panels (one per unit, a Bode pair, a
 * phase plane, a pole-zero map), the curves in each and the blocks of a sweep. write_*() then
 * write FILE.dat and FILE.gp, and run_gnuplot() spawns `gnuplot -d -c FILE.gp DATA OUTPUT`
 * without a shell, its standard error captured and shown only when it fails. The picture is
 * written to a temporary name and renamed when gnuplot succeeds, like every result file.
 */
#include "plot.h"

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

enum { T_SVG, T_PNG, T_PDF, T_TERM };
static const char *const term_ext[] = {".svg", ".png", ".pdf", NULL};

/* ---- small helpers ------------------------------------------------------------------------------ */

static void perr(mp_diags *d, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void perr(mp_diags *d, const char *fmt, ...) {
  mp_loc none = {NULL, 0, 0};
  va_list ap;
  va_start(ap, fmt);
  diag_vadd(d, DIAG_ERROR, none, fmt, ap);
  va_end(ap);
}

static void pnote(mp_diags *d, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void pnote(mp_diags *d, const char *fmt, ...) {
  mp_loc none = {NULL, 0, 0};
  va_list ap;
  va_start(ap, fmt);
  diag_vadd(d, DIAG_NOTE, none, fmt, ap);
  va_end(ap);
}

/* Item texts are compared as the case checker does: case and white space ignored. */
static int item_eq(const char *a, const char *b) {
  for (;;) {
    while (isspace((unsigned char)*a)) a++;
    while (isspace((unsigned char)*b)) b++;
    if (!*a || !*b) return !*a && !*b;
    if (tolower((unsigned char)*a) != tolower((unsigned char)*b)) return 0;
    a++, b++;
  }
}

static int has_prefix_ci(const char *s, const char *p) { return str_ieqn(s, p, strlen(p)); }

static int ends_with_ci(const char *s, const char *suffix) {
  size_t n = strlen(s), m = strlen(suffix);
  return n >= m && str_ieq(s + n - m, suffix);
}

/* A gnuplot string literal: single quotes (no escapes inside), a quote doubled; control
 * characters, which would end the command, become spaces. */
static void gp_str(strbuf *b, const char *s) {
  sb_putc(b, '\'');
  for (; *s; s++) {
    if (*s == '\'') sb_putc(b, '\'');
    sb_putc(b, (unsigned char)*s < 0x20 ? ' ' : *s);
  }
  sb_putc(b, '\'');
}

/* A gnuplot string in double quotes, where \n breaks the line: the title. */
static void gp_dqstr(strbuf *b, const char *s) {
  sb_putc(b, '"');
  for (; *s; s++) {
    if (*s == '\n') sb_puts(b, "\\n");
    else if (*s == '"' || *s == '\\') sb_putc(b, '\\'), sb_putc(b, *s);
    else sb_putc(b, (unsigned char)*s < 0x20 ? ' ' : *s);
  }
  sb_putc(b, '"');
}

/* s broken into lines of at most width characters (UTF-8 aware) at spaces; *lines counts them. */
static char *wrap_text(const char *s, int width, int *lines) {
  strbuf b = {0};
  *lines = 1;
  int col = 0;
  while (*s) {
    const char *w = s;
    int n = 0;
    while (*s && *s != ' ') {
      if (((unsigned char)*s & 0xC0) != 0x80) n++;
      s++;
    }
    if (col > 0 && col + 1 + n > width) {
      sb_putc(&b, '\n');
      (*lines)++;
      col = 0;
    } else if (col > 0) {
      sb_putc(&b, ' ');
      col++;
    }
    sb_putn(&b, w, (size_t)(s - w));
    col += n;
    while (*s == ' ') s++;
  }
  return sb_take(&b);
}

static void put_num(FILE *f, double v) {
  if (isfinite(v))
    fprintf(f, "%.12g", v);
  else
    fputs("NaN", f); /* gnuplot reads it as a missing point and breaks the line there */
}

static const char *base_name(const char *path) {
  const char *s = strrchr(path, '/');
  return s ? s + 1 : path;
}

/* path without its extension (the last '.' of the last component). */
static char *strip_ext(const char *path) {
  const char *b = base_name(path), *dot = strrchr(b, '.');
  return dot && dot > b ? xstrndup(path, (size_t)(dot - path)) : xstrdup(path);
}

/* "text [unit]" or the bare text. */
static char *col_label(const mp_column *c) {
  strbuf b = {0};
  sb_puts(&b, c->text);
  if (c->unit) sb_printf(&b, " [%s]", c->unit);
  return sb_take(&b);
}

/* Writes text to path through a temporary file in the same folder, renamed when complete. */
static int write_atomic(const char *path, const char *text, size_t len) {
  const char *b = base_name(path);
  char *dir = xstrndup(path, (size_t)(b - path));
  strbuf t = {0};
  sb_printf(&t, "%s.%s.tmpXXXXXX", dir, b);
  free(dir);
  char *tmp = sb_take(&t);
  int fd = mkstemp(tmp), err = 0;
  if (fd < 0) {
    err = errno;
    free(tmp);
    errno = err;
    return -1;
  }
  mode_t mask = umask(0);
  umask(mask);
  fchmod(fd, 0666 & ~mask);
  size_t off = 0;
  while (off < len) {
    ssize_t w = write(fd, text + off, len - off);
    if (w < 0) {
      if (errno == EINTR) continue;
      err = errno;
      break;
    }
    off += (size_t)w;
  }
  if (close(fd) != 0 && !err) err = errno;
  if (!err && file_commit(tmp, path) != 0) err = errno;
  if (err) unlink(tmp);
  free(tmp);
  errno = err;
  return err ? -1 : 0;
}

/* ---- SPEC ----------------------------------------------------------------------------------- */

typedef struct pspec {
  int term;          /* T_SVG, T_PNG, T_PDF, T_TERM */
  char *target;      /* the picture as given; NULL for the default STEM.svg */
  int points;        /* markers at the computed points */
  VEC(char *) items; /* words naming items ("a+b" kept whole) */
  VEC(char *) px;    /* x:y pairs */
  VEC(char *) py;
} pspec;

static void spec_free(pspec *ps) {
  free(ps->target);
  for (int i = 0; i < ps->items.n; i++) free(ps->items.v[i]);
  for (int i = 0; i < ps->px.n; i++) free(ps->px.v[i]), free(ps->py.v[i]);
  vec_free(ps->items);
  vec_free(ps->px);
  vec_free(ps->py);
}

/* Position of the first c in s outside parentheses and brackets, or -1. */
static int find_top(const char *s, char c) {
  int depth = 0;
  for (int i = 0; s[i]; i++) {
    if (s[i] == '(' || s[i] == '[') depth++;
    else if ((s[i] == ')' || s[i] == ']') && depth > 0) depth--;
    else if (s[i] == c && depth == 0) return i;
  }
  return -1;
}

static char *trim_dup(const char *s, size_t n) {
  while (n && isspace((unsigned char)*s)) s++, n--;
  while (n && isspace((unsigned char)s[n - 1])) n--;
  return xstrndup(s, n);
}

/* The word names a picture file: which format, or -1; -2 for an extension without a name. */
static int target_kind(const char *w) {
  for (int k = 0; term_ext[k]; k++)
    if (ends_with_ci(w, term_ext[k])) return strlen(w) > strlen(term_ext[k]) && w[strlen(w) - 5] != '/' ? k : -2;
  return -1;
}

/* A word that is no item but looks like a file name: the error then says what a picture is. */
static int looks_like_file(const char *w) {
  static const char *const other[] = {".jpg", ".jpeg", ".gif", ".eps", ".ps", ".bmp", ".tif", ".tiff",
                                      ".webp", ".html", ".txt", ".csv", ".dat", ".gp", NULL};
  for (int k = 0; other[k]; k++)
    if (ends_with_ci(w, other[k])) return 1;
  return strchr(w, '/') != NULL;
}

static int spec_parse(const char *spec, pspec *ps, mp_diags *d) {
  memset(ps, 0, sizeof *ps);
  ps->term = T_SVG;
  if (!spec || !*spec) {
    perr(d, "--plot needs a SPEC: FILE.svg, FILE.png, FILE.pdf, - (the terminal), items or x:y pairs");
    return 3;
  }
  const char *p = spec;
  int bad = 0;
  while (*p) {
    int n = find_top(p, ',');
    size_t len = n < 0 ? strlen(p) : (size_t)n;
    char *w = trim_dup(p, len);
    p += len;
    if (*p == ',') p++;
    if (!*w) {
      free(w);
      continue;
    }
    int tk = strcmp(w, "-") == 0 ? T_TERM : target_kind(w);
    if (tk == -2) {
      perr(d, "--plot: '%s' is not a file name: a plot file name ends in .svg, .png or .pdf", w);
      bad = 1;
      free(w);
    } else if (tk >= 0) {
      if (ps->target) {
        perr(d, "--plot: two pictures asked for ('%s' and '%s'); give one", ps->target, w);
        bad = 1;
        free(w);
        continue;
      }
      for (const char *c = w; *c; c++)
        if ((unsigned char)*c < 0x20) {
          perr(d, "--plot: the file name holds a control character");
          bad = 1;
          break;
        }
      ps->term = tk;
      ps->target = w;
    } else if (str_ieq(w, "points") || str_ieq(w, "markers")) {
      ps->points = 1;
      free(w);
    } else if (find_top(w, ':') >= 0) {
      int c = find_top(w, ':');
      char *x = trim_dup(w, (size_t)c), *y = trim_dup(w + c + 1, strlen(w + c + 1));
      if (!*x || !*y || find_top(y, ':') >= 0) {
        perr(d, "--plot: '%s' is not an x:y pair of items", w);
        bad = 1;
        free(x);
        free(y);
      } else {
        vec_push(ps->px, x);
        vec_push(ps->py, y);
      }
      free(w);
    } else {
      vec_push(ps->items, w);
    }
  }
  if (bad) {
    spec_free(ps);
    return 3;
  }
  return 0;
}

/* ---- plans: what each table becomes --------------------------------------------------------- */

enum { P_ABS, P_PAIR, P_DB, P_ARG, P_PZ };

typedef struct panel {
  int kind;
  int xcol;          /* table column of the abscissa (P_ABS, P_DB, P_ARG) or of x (P_PAIR) */
  ivec ycols;
  char *xlabel, *ylabel;
  int logx;
} panel;

typedef struct pz_point {
  double re, im;
  int set;           /* 0 poles, k > 0 the zeros of output k-1 */
} pz_point;

typedef struct plan {
  const mp_table *t; /* NULL for a pole-zero map */
  int section;
  const char *kind;
  int sweep;         /* column of the swept parameter, or -1 */
  VEC(panel) panels;
  ivec bstart;       /* first row of each block (one per run of a sweep); bstart.n blocks */
  char *title;
  VEC(pz_point) pz;
  VEC(char *) pz_outputs;
  char *out, *gp, *dat;
} plan;

typedef VEC(plan) planvec;

static void panel_free(panel *p) {
  vec_free(p->ycols);
  free(p->xlabel);
  free(p->ylabel);
}

static void plan_free(plan *p) {
  for (int i = 0; i < p->panels.n; i++) panel_free(&p->panels.v[i]);
  vec_free(p->panels);
  vec_free(p->bstart);
  vec_free(p->pz);
  for (int i = 0; i < p->pz_outputs.n; i++) free(p->pz_outputs.v[i]);
  vec_free(p->pz_outputs);
  free(p->title);
  free(p->out);
  free(p->gp);
  free(p->dat);
}

static double cell(const mp_table *t, int row, int col) { return t->data.v[(size_t)row * (size_t)t->cols.n + (size_t)col]; }

static int find_col(const mp_table *t, const char *name) {
  for (int j = 0; j < t->cols.n; j++)
    if (item_eq(t->cols.v[j].text, name)) return j;
  return -1;
}

/* The column "pre(name)" or "|name|" of a frequency table. */
static int find_wrapped(const mp_table *t, const char *pre, const char *name, const char *post) {
  strbuf b = {0};
  sb_printf(&b, "%s%s%s", pre, name, post);
  int j = find_col(t, sb_str(&b));
  sb_free(&b);
  return j;
}

static int is_freq_kind(const char *k) { return !strcmp(k, "ac") || !strcmp(k, "fre"); }

/* The abscissa column of a table (and its sweep column), or -1 when it is not drawn against one:
 * time for tr and tra, freq for ac and fre, the swept parameter of a DC sweep or of a DC in a
 * section with SWEEP (those have more than one row; a plain DC has one). */
static int abscissa(const mp_table *t, int *sweep) {
  *sweep = -1;
  const char *want = NULL;
  if (!strcmp(t->kind, "tr") || !strcmp(t->kind, "tra")) want = "time";
  else if (is_freq_kind(t->kind)) want = "freq";
  else if (!strcmp(t->kind, "dc")) return table_rows(t) >= 2 && t->cols.n >= 2 ? 0 : -1;
  if (!want) return -1;
  for (int j = 0; j < t->cols.n && j < 2; j++)
    if (item_eq(t->cols.v[j].text, want)) {
      if (j == 1) *sweep = 0;
      return j;
    }
  return -1;
}

static char *title_of(const mp_results *r, int section, const char *label, const mp_table *t) {
  strbuf b = {0};
  sb_printf(&b, "%s — %d. %s", r->title && *r->title ? r->title : r->stem, section, label);
  if (t && t->failed) sb_puts(&b, " (stopped early)");
  return sb_take(&b);
}

static panel *add_panel(plan *pl, int kind, int xcol) {
  panel p;
  memset(&p, 0, sizeof p);
  p.kind = kind;
  p.xcol = xcol;
  vec_push(pl->panels, p);
  return &pl->panels.v[pl->panels.n - 1];
}

/* The y-axis label of a panel of items: "yA [m]", "yA, yB [m]", "[m]" when the names are long,
 * or the labels of the items when their units differ. */
static char *items_label(const mp_table *t, const ivec *cols) {
  strbuf b = {0};
  const char *u = t->cols.v[cols->v[0]].unit;
  int same = 1;
  for (int i = 1; i < cols->n; i++) {
    const char *v = t->cols.v[cols->v[i]].unit;
    if (!u || !v || strcmp(u, v) != 0) same = 0;
  }
  for (int i = 0; i < cols->n; i++) {
    const mp_column *c = &t->cols.v[cols->v[i]];
    if (i) sb_puts(&b, ", ");
    sb_puts(&b, c->text);
    if (!same && c->unit) sb_printf(&b, " [%s]", c->unit);
  }
  if (same && u) {
    if (b.len > 32) b.len = 0;
    else sb_putc(&b, ' ');
    sb_printf(&b, "[%s]", u);
  } else if (b.len > 48) {
    b.len = 0;
    sb_puts(&b, "value");
  }
  return sb_take(&b);
}

/* Panels of the items in cols against the abscissa: one per unit (first appearance order),
 * items without a unit one each. */
static void unit_panels(plan *pl, const mp_table *t, int xcol, const ivec *cols, int kind, int logx) {
  int *done = xcalloc((size_t)cols->n + 1, sizeof(int));
  for (int i = 0; i < cols->n; i++) {
    if (done[i]) continue;
    panel *p = add_panel(pl, kind, xcol);
    p->logx = logx;
    const char *u = t->cols.v[cols->v[i]].unit;
    for (int k = i; k < cols->n; k++) {
      const char *v = t->cols.v[cols->v[k]].unit;
      if (!done[k] && (k == i || (u && v && strcmp(u, v) == 0))) {
        done[k] = 1;
        vec_push(p->ycols, cols->v[k]);
      }
    }
    p->ylabel = items_label(t, &p->ycols);
  }
  free(done);
}

static char *x_label(const mp_table *t, int xcol) {
  const mp_column *c = &t->cols.v[xcol];
  if (str_ieq(c->text, "freq")) {
    strbuf b = {0};
    sb_printf(&b, "frequency [%s]", c->unit ? c->unit : "Hz");
    return sb_take(&b);
  }
  return col_label(c);
}

/* Which of the requested words a table resolves: the columns (for frequency tables the outputs,
 * whose columns are dB(w) and arg(w)) and "a+b" groups whose parts all resolve. */
typedef struct wanted {
  ivec cols;         /* single items, grouped by unit later */
  ivec db, arg;      /* frequency tables: outputs' dB and phase columns */
  VEC(ivec) groups;  /* a+b */
} wanted;

static int resolve_word(const mp_table *t, const char *w, wanted *o) {
  int j = find_col(t, w);
  int freq = is_freq_kind(t->kind);
  if (freq && j < 0) {
    int jd = find_wrapped(t, "dB(", w, ")"), ja = find_wrapped(t, "arg(", w, ")");
    if (jd >= 0 || ja >= 0) {
      if (jd >= 0) vec_push(o->db, jd);
      if (ja >= 0) vec_push(o->arg, ja);
      return 1;
    }
  }
  if (j >= 0) {
    if (freq && has_prefix_ci(t->cols.v[j].text, "dB(")) vec_push(o->db, j);
    else if (freq && has_prefix_ci(t->cols.v[j].text, "arg(")) vec_push(o->arg, j);
    else vec_push(o->cols, j);
    return 1;
  }
  if (find_top(w, '+') < 0) return 0;
  ivec g = {0};
  const char *p = w;
  for (;;) {
    int n = find_top(p, '+');
    char *part = trim_dup(p, n < 0 ? strlen(p) : (size_t)n);
    int k = find_col(t, part);
    free(part);
    if (k < 0) {
      vec_free(g);
      return 0;
    }
    vec_push(g, k);
    if (n < 0) break;
    p += n + 1;
  }
  vec_push(o->groups, g);
  return 1;
}

static void wanted_free(wanted *o) {
  vec_free(o->cols);
  vec_free(o->db);
  vec_free(o->arg);
  for (int i = 0; i < o->groups.n; i++) vec_free(o->groups.v[i]);
  vec_free(o->groups);
}

/* Builds the plan of one table; returns 0 when nothing of it is drawn. found[] marks the words
 * of the spec (items, then pairs) this table resolves. */
static int plan_table(const mp_results *r, const mp_table *t, const pspec *ps, int *found, plan *pl) {
  memset(pl, 0, sizeof *pl);
  pl->t = t;
  pl->section = t->section;
  pl->kind = t->kind;
  int nr = table_rows(t);
  int sweep, xc = abscissa(t, &sweep);
  if (nr == 0) return 0;
  pl->sweep = sweep;
  int freq = is_freq_kind(t->kind);
  int logx = 0;
  if (freq && xc >= 0) {
    logx = 1;
    for (int i = 0; i < nr; i++)
      if (!(cell(t, i, xc) > 0)) logx = 0;
  }
  int explicit_ = ps->items.n > 0 || ps->px.n > 0;
  wanted w;
  memset(&w, 0, sizeof w);
  if (xc >= 0) {
    if (!explicit_) {
      for (int j = 0; j < t->cols.n; j++) {
        if (j == xc || j == sweep) continue;
        const char *tx = t->cols.v[j].text;
        if (freq && has_prefix_ci(tx, "dB(")) vec_push(w.db, j);
        else if (freq && has_prefix_ci(tx, "arg(")) vec_push(w.arg, j);
        else if (!freq) vec_push(w.cols, j);
      }
    } else {
      for (int i = 0; i < ps->items.n; i++)
        if (resolve_word(t, ps->items.v[i], &w)) found[i] = 1;
    }
    unit_panels(pl, t, xc, &w.cols, P_ABS, logx);
    for (int g = 0; g < w.groups.n; g++) {
      panel *p = add_panel(pl, P_ABS, xc);
      p->logx = logx;
      for (int k = 0; k < w.groups.v[g].n; k++) vec_push(p->ycols, w.groups.v[g].v[k]);
      p->ylabel = items_label(t, &p->ycols);
    }
    if (w.db.n) {
      panel *p = add_panel(pl, P_DB, xc);
      p->logx = logx;
      for (int k = 0; k < w.db.n; k++) vec_push(p->ycols, w.db.v[k]);
      p->ylabel = xstrdup("magnitude [dB]");
    }
    if (w.arg.n) {
      panel *p = add_panel(pl, P_ARG, xc);
      p->logx = logx;
      for (int k = 0; k < w.arg.n; k++) vec_push(p->ycols, w.arg.v[k]);
      p->ylabel = xstrdup("phase [°]");
    }
    for (int i = 0; i < pl->panels.n; i++) pl->panels.v[i].xlabel = x_label(t, xc);
  }
  /* pairs: any two columns of the table, the abscissa included */
  for (int i = 0; i < ps->px.n; i++) {
    int jx = find_col(t, ps->px.v[i]), jy = find_col(t, ps->py.v[i]);
    if (jx < 0 || jy < 0) continue;
    found[ps->items.n + i] = 1;
    panel *p = add_panel(pl, P_PAIR, jx);
    vec_push(p->ycols, jy);
    p->xlabel = col_label(&t->cols.v[jx]);
    p->ylabel = col_label(&t->cols.v[jy]);
  }
  wanted_free(&w);
  if (pl->panels.n == 0) return 0;
  /* blocks: a new run of a sweep starts where the swept value changes */
  vec_push(pl->bstart, 0);
  if (sweep >= 0)
    for (int i = 1; i < nr; i++)
      if (cell(t, i, sweep) != cell(t, i - 1, sweep)) vec_push(pl->bstart, i);
  pl->title = title_of(r, t->section, t->label ? t->label : t->kind, t);
  return 1;
}

/* ---- pole-zero maps ------------------------------------------------------------------------- */

static int pz_output_index(plan *pl, const char *name) {
  for (int i = 0; i < pl->pz_outputs.n; i++)
    if (item_eq(pl->pz_outputs.v[i], name)) return i;
  vec_push(pl->pz_outputs, xstrdup(name));
  return pl->pz_outputs.n - 1;
}

/* Reads DIR/STEM.N.pz.txt (analyses.md 3): `pole K RE IM FN ZETA`, `zero K RE IM OUTPUT`; other
 * lines are ignored. Returns 0, or -1 when the file cannot be read. */
static int pz_read_file(const char *path, plan *pl) {
  FILE *f = fopen(path, "r");
  if (!f) return -1;
  char line[4096];
  while (fgets(line, sizeof line, f)) {
    char *p = line;
    while (isspace((unsigned char)*p)) p++;
    int zero = strncmp(p, "zero", 4) == 0 && isspace((unsigned char)p[4]);
    int pole = strncmp(p, "pole", 4) == 0 && isspace((unsigned char)p[4]);
    if (!zero && !pole) continue;
    char *e;
    p += 4;
    strtol(p, &e, 10);
    if (e == p) continue;
    p = e;
    double re = strtod(p, &e);
    if (e == p) continue;
    p = e;
    double im = strtod(p, &e);
    if (e == p) continue;
    p = e;
    pz_point q = {re, im, 0};
    if (zero) {
      while (isspace((unsigned char)*p)) p++;
      size_t n = strlen(p);
      while (n && isspace((unsigned char)p[n - 1])) n--;
      char *name = xstrndup(p, n);
      q.set = 1 + pz_output_index(pl, *name ? name : "output");
      free(name);
    }
    vec_push(pl->pz, q);
  }
  fclose(f);
  return 0;
}

/* A "pz" table in the results: columns re and im (real, imag accepted), and optionally zero
 * (nonzero for a zero) and output (the index of the output, from 1). */
static int pz_from_table(const mp_table *t, plan *pl) {
  int jre = find_col(t, "re"), jim = find_col(t, "im");
  if (jre < 0) jre = find_col(t, "real");
  if (jim < 0) jim = find_col(t, "imag");
  int jz = find_col(t, "zero"), jo = find_col(t, "output");
  if (jre < 0 || jim < 0) return -1;
  for (int i = 0; i < table_rows(t); i++) {
    pz_point q = {cell(t, i, jre), cell(t, i, jim), 0};
    if (jz >= 0 && cell(t, i, jz) != 0) {
      int k = jo >= 0 && cell(t, i, jo) >= 1 ? (int)cell(t, i, jo) : 1;
      char name[32];
      snprintf(name, sizeof name, "output %d", k);
      q.set = 1 + pz_output_index(pl, name);
    }
    vec_push(pl->pz, q);
  }
  return 0;
}

static char *pz_path(const mp_results *r, const char *outdir, int section) {
  strbuf b = {0};
  sb_printf(&b, "%s.%d.pz.txt", r->stem, section);
  char *p = path_join(outdir, sb_str(&b));
  sb_free(&b);
  return p;
}

static void pz_finish(const mp_results *r, plan *pl, int section) {
  pl->section = section;
  pl->kind = "pz";
  pl->sweep = -1;
  pl->title = title_of(r, section, "pole-zero map", pl->t);
  panel *p = add_panel(pl, P_PZ, -1);
  p->xlabel = xstrdup("real part [1/s]");
  p->ylabel = xstrdup("imaginary part [rad/s]");
}

/* The pole-zero maps: every "pz" table, and when there is none, the STEM.N.pz.txt files of DIR
 * that this run wrote (not older than its JSON summary by more than the run took). */
static void plan_pz(const mp_results *r, const char *outdir, planvec *plans, mp_diags *d, int quiet) {
  int any = 0;
  for (int i = 0; i < r->tables.n; i++) {
    const mp_table *t = r->tables.v[i];
    if (strcmp(t->kind, "pz") != 0) continue;
    any = 1;
    plan pl;
    memset(&pl, 0, sizeof pl);
    pl.t = t;
    int ok = -1;
    if (outdir) {
      char *path = pz_path(r, outdir, t->section);
      ok = pz_read_file(path, &pl);
      free(path);
    }
    if (ok != 0) ok = pz_from_table(t, &pl);
    if (ok != 0 || pl.pz.n == 0) {
      if (!quiet) pnote(d, "--plot: section %d: the pole-zero map needs -o DIR (it is drawn from DIR/%s.%d.pz.txt)",
                        t->section, r->stem, t->section);
      plan_free(&pl);
      continue;
    }
    pz_finish(r, &pl, t->section);
    vec_push(*plans, pl);
  }
  if (any || !outdir) return;
  char *json = path_join(outdir, "");
  strbuf jb = {0};
  sb_printf(&jb, "%s%s.json", json, r->stem);
  free(json);
  struct stat js;
  int have_json = stat(sb_str(&jb), &js) == 0;
  sb_free(&jb);
  double wall = 0;
  for (int i = 0; i < r->tables.n; i++) wall += r->tables.v[i]->stats.wall_seconds;
  DIR *dir = opendir(outdir);
  if (!dir) return;
  struct dirent *e;
  size_t sl = strlen(r->stem);
  while ((e = readdir(dir))) {
    const char *n = e->d_name;
    if (strncmp(n, r->stem, sl) != 0 || n[sl] != '.' || !isdigit((unsigned char)n[sl + 1])) continue;
    char *end;
    long sec = strtol(n + sl + 1, &end, 10);
    if (strcmp(end, ".pz.txt") != 0 || sec < 1 || sec > 100000) continue;
    char *path = path_join(outdir, n);
    struct stat st;
    int fresh = stat(path, &st) == 0 && have_json &&
                (double)st.st_mtim.tv_sec + st.st_mtim.tv_nsec * 1e-9 >=
                    (double)js.st_mtim.tv_sec + js.st_mtim.tv_nsec * 1e-9 - wall - 2.0;
    plan pl;
    memset(&pl, 0, sizeof pl);
    if (fresh && pz_read_file(path, &pl) == 0 && pl.pz.n > 0) {
      pz_finish(r, &pl, (int)sec);
      vec_push(*plans, pl);
    } else {
      plan_free(&pl);
    }
    free(path);
  }
  closedir(dir);
}

/* ---- the data file -------------------------------------------------------------------------- */

static char *data_text(const plan *pl) {
  char *tmp = NULL;
  size_t len = 0;
  FILE *f = open_memstream(&tmp, &len);
  if (!f) return NULL;
  fprintf(f, "# %s\n", pl->title);
  if (pl->t && pl->panels.v[0].kind != P_PZ) {
    const mp_table *t = pl->t;
    fputs("# columns:", f);
    for (int j = 0; j < t->cols.n; j++) {
      char *l = col_label(&t->cols.v[j]);
      fprintf(f, "%s %d %s", j ? " |" : "", j + 1, l);
      free(l);
    }
    fputc('\n', f);
    int nr = table_rows(t);
    for (int k = 0; k < pl->bstart.n; k++) {
      int r0 = pl->bstart.v[k], r1 = k + 1 < pl->bstart.n ? pl->bstart.v[k + 1] : nr;
      if (k) fputs("\n\n", f);
      if (pl->sweep >= 0) {
        fprintf(f, "# block %d: %s = ", k, t->cols.v[pl->sweep].text);
        put_num(f, cell(t, r0, pl->sweep));
        fputc('\n', f);
      }
      for (int i = r0; i < r1; i++) {
        for (int j = 0; j < t->cols.n; j++) {
          if (j) fputc(' ', f);
          put_num(f, cell(t, i, j));
        }
        fputc('\n', f);
      }
    }
  } else {
    /* one block per non-empty set: the poles, then the zeros of each output */
    fputs("# columns: 1 real part [1/s] | 2 imaginary part [rad/s]\n", f);
    int block = 0;
    for (int s = 0; s <= pl->pz_outputs.n; s++) {
      int have = 0;
      for (int i = 0; i < pl->pz.n; i++) have |= pl->pz.v[i].set == s;
      if (!have) continue;
      if (block) fputs("\n\n", f);
      fprintf(f, "# block %d: %s%s\n", block++, s ? "zeros of " : "poles", s ? pl->pz_outputs.v[s - 1] : "");
      for (int i = 0; i < pl->pz.n; i++)
        if (pl->pz.v[i].set == s) {
          put_num(f, pl->pz.v[i].re);
          fputc(' ', f);
          put_num(f, pl->pz.v[i].im);
          fputc('\n', f);
        }
    }
  }
  if (fclose(f) != 0) {
    free(tmp);
    return NULL;
  }
  return tmp;
}

/* ---- the script ----------------------------------------------------------------------------- */

/* Heights of the panels: SVG/PNG/PDF pixels, or terminal lines. */
static int panel_height(int kind, int npanels, int term) {
  if (term == T_TERM) {
    switch (kind) {
      case P_PAIR: case P_PZ: return 26;
      default: return npanels == 1 ? 26 : 17;
    }
  }
  switch (kind) {
    case P_PAIR: return 460;
    case P_PZ: return 520;
    case P_DB: case P_ARG: return 300;
    default: return npanels == 1 ? 420 : 250;
  }
}

static int term_width(void) {
  struct winsize ws;
  int w = 0;
  if (isatty(STDOUT_FILENO) && ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0) w = ws.ws_col;
  if (w <= 0 && getenv("COLUMNS")) w = atoi(getenv("COLUMNS"));
  if (w <= 0) w = 100;
  return w < 60 ? 60 : w > 240 ? 240 : w;
}

static const char *const palette[] = {"#0072b2", "#d55e00", "#009e73", "#cc79a7",
                                      "#e69f00", "#56b4e9", "#000000", "#999999"};

static void script_terminal(strbuf *b, int term, int width, int height) {
  switch (term) {
    case T_SVG:
      sb_printf(b, "set terminal svg size %d,%d fixed noenhanced font 'Sans,12' background rgb 'white'\n", width, height);
      break;
    case T_PNG:
      sb_printf(b,
                "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n"
                "  set terminal pngcairo size %d,%d noenhanced font 'Sans,10' background rgb 'white'\n"
                "} else {\n"
                "  set terminal png size %d,%d noenhanced background rgb 'white'\n"
                "}\n",
                width, height, width, height);
      break;
    case T_PDF:
      sb_printf(b, "set terminal pdfcairo size %.2fin,%.2fin noenhanced font 'Sans,9'\n", width / 100.0, height / 100.0);
      break;
    default:
      sb_printf(b, "set terminal dumb size %d,%d noenhanced\n", width, height);
  }
}

/* Smallest and largest finite value of a column (both NaN when there is none). */
static void col_range(const mp_table *t, int col, double *lo, double *hi) {
  *lo = INFINITY, *hi = -INFINITY;
  for (int i = 0; i < table_rows(t); i++) {
    double v = cell(t, i, col);
    if (isfinite(v)) *lo = fmin(*lo, v), *hi = fmax(*hi, v);
  }
  if (*lo > *hi) *lo = *hi = NAN;
}

/* Tics of a phase axis every 15, 30, 45, 90, 180 or 360 degrees, at most about 8. */
static double phase_step(const plan *pl, const panel *p) {
  double lo = INFINITY, hi = -INFINITY;
  for (int i = 0; i < table_rows(pl->t); i++)
    for (int k = 0; k < p->ycols.n; k++) {
      double v = cell(pl->t, i, p->ycols.v[k]);
      if (isfinite(v)) lo = fmin(lo, v), hi = fmax(hi, v);
    }
  if (!(hi > lo)) return 45;
  static const double steps[] = {15, 30, 45, 90, 180, 360, 720};
  for (int i = 0; i < 7; i++)
    if ((hi - lo) / steps[i] <= 8) return steps[i];
  return 1440;
}

/* The curve title: the item ("yA"; for Bode panels the output inside dB(...)/arg(...)), and
 * the swept value. */
static char *curve_title(const plan *pl, const panel *p, int col, int block) {
  const mp_table *t = pl->t;
  strbuf b = {0};
  const char *tx = t->cols.v[col].text;
  int single = p->ycols.n == 1;
  if (p->kind == P_DB || p->kind == P_ARG) {
    const char *open = strchr(tx, '(');
    size_t n = strlen(tx);
    if (open && n && tx[n - 1] == ')') sb_putn(&b, open + 1, (size_t)(tx + n - 1 - open - 1));
    else sb_puts(&b, tx);
  } else if (!single || p->kind == P_PAIR) {
    if (p->kind != P_PAIR) sb_puts(&b, tx);
  } else if (pl->sweep < 0) {
    sb_puts(&b, tx);
  }
  if (pl->sweep >= 0) {
    char num[40];
    fmt_num(num, sizeof num, cell(t, pl->bstart.v[block], pl->sweep));
    if (b.len) sb_puts(&b, ", ");
    sb_printf(&b, "%s = %s", t->cols.v[pl->sweep].text, num);
  }
  return sb_take(&b);
}

static int curve_count(const plan *pl, const panel *p) {
  if (p->kind == P_PZ) {
    int n = 0;
    for (int s = 0; s <= pl->pz_outputs.n; s++)
      for (int i = 0; i < pl->pz.n; i++)
        if (pl->pz.v[i].set == s) {
          n++;
          break;
        }
    return n;
  }
  return p->ycols.n * pl->bstart.n;
}

static void script_pz(strbuf *b, const plan *pl) {
  double xlo = 0, xhi = 0, ym = 0;
  for (int i = 0; i < pl->pz.n; i++) {
    double re = pl->pz.v[i].re, im = pl->pz.v[i].im;
    if (isfinite(re)) xlo = fmin(xlo, re), xhi = fmax(xhi, re);
    if (isfinite(im)) ym = fmax(ym, fabs(im));
  }
  double span = xhi - xlo;
  if (span <= 0) span = fmax(ym, 1.0);
  if (ym <= 0) ym = 0.25 * span;
  sb_printf(b, "set xrange [%.12g:%.12g]\n", xlo - 0.12 * span, xhi + 0.12 * span);
  sb_printf(b, "set yrange [%.12g:%.12g]\n", -1.15 * ym, 1.15 * ym);
  sb_puts(b, "set xzeroaxis ls 102\nset yzeroaxis ls 102\n");
  sb_puts(b, "plot");
  int k = 0, block = 0;
  for (int s = 0; s <= pl->pz_outputs.n; s++) {
    int have = 0;
    for (int i = 0; i < pl->pz.n; i++) have |= pl->pz.v[i].set == s;
    if (have) {
      int c = (s - 1) % 7;
      sb_printf(b, "%s datafile index %d using 1:2 with points lc rgb '%s' pt %d ps 1.8 lw 2 title ", k ? ", \\\n    " : "",
                block++, s == 0 ? palette[1] : palette[c >= 1 ? c + 1 : c], s == 0 ? 2 : 6);
      if (s == 0) {
        gp_str(b, "poles");
      } else {
        strbuf t = {0};
        sb_printf(&t, "zeros of %s", pl->pz_outputs.v[s - 1]);
        gp_str(b, sb_str(&t));
        sb_free(&t);
      }
      k++;
    }
  }
  sb_putc(b, '\n');
  sb_puts(b, "unset xzeroaxis\nunset yzeroaxis\nset autoscale\n");
}

static char *script_text(const plan *pl, const pspec *ps) {
  strbuf b = {0};
  int term = ps->term;
  int np = pl->panels.n, total = 0;
  for (int i = 0; i < np; i++) total += panel_height(pl->panels.v[i].kind, np, term);
  int width = term == T_TERM ? term_width() : 900, tlines;
  char *title = wrap_text(pl->title, term == T_TERM ? width - 4 : 90, &tlines);
  int top = term == T_TERM ? 1 + tlines : 44 + 20 * (tlines - 1), height = total + top;
  const char *outname = pl->out ? base_name(pl->out) : "-";
  sb_puts(&b, "# ");
  sb_puts(&b, base_name(pl->gp));
  sb_puts(&b, " — gnuplot script written by mpsim: ");
  sb_puts(&b, pl->title);
  sb_puts(&b, "\n# Draws ");
  sb_puts(&b, term == T_TERM ? "in the terminal" : outname);
  sb_printf(&b, " from %s. Edit it and rerun, in this folder:\n#   gnuplot %s\n", base_name(pl->dat), base_name(pl->gp));
  sb_puts(&b, "# (mpsim runs it as: gnuplot -d -c SCRIPT DATA OUTPUT)\n");
  sb_puts(&b, "datafile = ");
  gp_str(&b, base_name(pl->dat));
  sb_puts(&b, "\noutfile = ");
  gp_str(&b, outname);
  sb_puts(&b, "\nif (ARGC >= 2) { datafile = ARG1; outfile = ARG2 }\n");
  sb_puts(&b, "set encoding utf8\n");
  script_terminal(&b, term, width, height);
  if (term != T_TERM) sb_puts(&b, "set output outfile\n");
  for (int i = 0; i < 8; i++) {
    if (term == T_TERM) sb_printf(&b, "set linetype %d pt 'o'\n", i + 1);
    else sb_printf(&b, "set linetype %d lc rgb '%s' lw 1.6 pt 7 ps 0.45\n", i + 1, palette[i]);
  }
  sb_puts(&b,
          "set linetype cycle 8\n"
          "set style line 100 lc rgb '#dddddd' lw 1\n"
          "set style line 101 lc rgb '#eeeeee' lw 1\n"
          "set style line 102 lc rgb '#808080' lw 1\n"
          "set border lc rgb '#404040'\n"
          "set key outside top right horizontal reverse Left samplen 2 width 2\n"
          "set datafile commentschars '#'\n");
  if (term != T_TERM) sb_puts(&b, "set lmargin 12\nset rmargin 4\n");
  sb_puts(&b, "set multiplot title ");
  gp_dqstr(&b, title);
  free(title);
  if (term != T_TERM) sb_puts(&b, " font ',13'");
  sb_putc(&b, '\n');
  int y = total;
  for (int i = 0; i < np; i++) {
    const panel *p = &pl->panels.v[i];
    int h = panel_height(p->kind, np, term);
    y -= h;
    sb_printf(&b, "\n# panel %d: %s\n", i + 1, p->ylabel);
    sb_printf(&b, "set origin 0,%.6f\nset size 1,%.6f\n", (double)y / height, (double)h / height);
    /* stacked panels against the same abscissa share the label of the lowest */
    const panel *next = i + 1 < np ? &pl->panels.v[i + 1] : NULL;
    int share = next && p->kind != P_PAIR && next->kind != P_PAIR && p->kind != P_PZ && next->kind != P_PZ;
    sb_puts(&b, "set xlabel ");
    gp_str(&b, share ? "" : p->xlabel);
    sb_puts(&b, "\nset ylabel ");
    gp_str(&b, p->ylabel);
    sb_putc(&b, '\n');
    if (p->logx) sb_puts(&b, "set logscale x 10\nset format x '%g'\n");
    else sb_puts(&b, "unset logscale x\nset format x\n");
    if (term == T_TERM) sb_puts(&b, "unset grid\n"); /* a grid of characters hides the curves */
    else if (p->logx) sb_puts(&b, "set grid xtics mxtics ytics ls 100, ls 101\n");
    else sb_puts(&b, "set grid xtics ytics ls 100\n");
    if (p->kind == P_ARG) sb_printf(&b, "set ytics %g\n", phase_step(pl, p));
    else sb_puts(&b, "set ytics autofreq\n");
    sb_puts(&b, p->kind == P_PAIR || p->kind == P_PZ ? "set autoscale x\n" : "set autoscale xfix\n");
    int nc = curve_count(pl, p);
    sb_puts(&b, nc > 1 ? "set key\n" : "unset key\n");
    if (p->kind == P_PZ) {
      script_pz(&b, pl);
      continue;
    }
    if (p->kind == P_PAIR) {
      /* where each trajectory starts: a dot, and the word on the first, on the inner side */
      double xlo, xhi;
      col_range(pl->t, p->xcol, &xlo, &xhi);
      for (int blk = 0; blk < pl->bstart.n; blk++) {
        double x0 = cell(pl->t, pl->bstart.v[blk], p->xcol), y0 = cell(pl->t, pl->bstart.v[blk], p->ycols.v[0]);
        if (!isfinite(x0) || !isfinite(y0)) continue;
        int right = x0 > 0.5 * (xlo + xhi);
        sb_printf(&b, "set label %d %s at %.12g,%.12g %s point pt 7 ps 0.9 offset %s,0.6\n", blk + 1, blk ? "''" : "'start'",
                  x0, y0, right ? "right" : "left", right ? "-0.8" : "0.8");
      }
      sb_puts(&b, "set offsets graph 0.04, graph 0.04, graph 0.06, graph 0.06\n");
    } else {
      /* a constant curve: a range around it, not gnuplot's warning and a range of rounding */
      double lo = INFINITY, hi = -INFINITY;
      for (int c = 0; c < p->ycols.n; c++) {
        double a, z;
        col_range(pl->t, p->ycols.v[c], &a, &z);
        lo = fmin(lo, a), hi = fmax(hi, z);
      }
      if (isfinite(lo) && hi - lo <= 1e-9 * fmax(fabs(lo), fabs(hi))) {
        double c = 0.5 * (lo + hi), w = c != 0 ? fabs(c) * 0.5 : 1;
        sb_printf(&b, "set yrange [%.12g:%.12g]\n", c - w, c + w);
      }
    }
    sb_puts(&b, "plot");
    int k = 0;
    for (int c = 0; c < p->ycols.n; c++)
      for (int blk = 0; blk < pl->bstart.n; blk++) {
        int lt = pl->bstart.n > 1 ? blk % 8 + 1 : c % 8 + 1;
        int dt = pl->bstart.n > 1 ? c % 5 + 1 : 1;
        sb_puts(&b, k ? ", \\\n    datafile" : " datafile");
        if (pl->bstart.n > 1) sb_printf(&b, " index %d", blk);
        sb_printf(&b, " using %d:%d with %s lt %d dt %d title ", p->xcol + 1, p->ycols.v[c] + 1,
                  ps->points ? "linespoints" : "lines", lt, dt);
        char *ct = curve_title(pl, p, p->ycols.v[c], blk);
        gp_str(&b, ct);
        free(ct);
        k++;
      }
    sb_putc(&b, '\n');
    sb_puts(&b, p->kind == P_PAIR ? "unset label\nset offsets 0, 0, 0, 0\n" : "set autoscale y\n");
  }
  sb_puts(&b, "\nunset multiplot\n");
  return sb_take(&b);
}

/* ---- running gnuplot ------------------------------------------------------------------------ */

/* The program on PATH (an empty entry is the current folder), or NULL. Caller frees. */
static char *find_program(const char *prog) {
  const char *path = getenv("PATH");
  if (!path) path = "/usr/local/bin:/usr/bin:/bin";
  for (;;) {
    const char *c = strchr(path, ':');
    size_t n = c ? (size_t)(c - path) : strlen(path);
    char *dir = n ? xstrndup(path, n) : xstrdup(".");
    char *full = path_join(dir, prog);
    free(dir);
    struct stat st;
    if (stat(full, &st) == 0 && S_ISREG(st.st_mode) && access(full, X_OK) == 0) return full;
    free(full);
    if (!c) return NULL;
    path = c + 1;
  }
}

/* Runs `gnuplot -d -c gp dat out` (out "-" for the terminal, whose picture goes to our standard
 * output). Returns 0, or -1 with *why set (malloc'ed): the exit status and what gnuplot said. */
static int run_gnuplot(const char *gnuplot, const char *gp, const char *dat, const char *out, char **why) {
  *why = NULL;
  const char *tmpdir = getenv("TMPDIR");
  char *logname = path_join(tmpdir && *tmpdir ? tmpdir : "/tmp", "mpsim-gnuplot.XXXXXX");
  int log = mkstemp(logname);
  if (log < 0) {
    free(logname);
    logname = xstrdup("/tmp/mpsim-gnuplot.XXXXXX");
    log = mkstemp(logname);
  }
  if (log >= 0) unlink(logname);
  free(logname);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  if (log >= 0) {
    posix_spawn_file_actions_adddup2(&fa, log, 2);
    if (strcmp(out, "-") != 0) posix_spawn_file_actions_adddup2(&fa, log, 1);
    posix_spawn_file_actions_addclose(&fa, log);
  }
  char *argv[] = {"gnuplot", "-d", "-c", (char *)gp, (char *)dat, (char *)out, NULL};
  fflush(NULL);
  pid_t pid;
  int rc = posix_spawn(&pid, gnuplot, &fa, NULL, argv, environ);
  posix_spawn_file_actions_destroy(&fa);
  strbuf b = {0};
  if (rc != 0) {
    sb_printf(&b, "cannot run %s: %s", gnuplot, strerror(rc));
    if (log >= 0) close(log);
    *why = sb_take(&b);
    return -1;
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) {
      status = -1;
      break;
    }
  int ok = status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0;
  if (!ok) {
    if (status != -1 && WIFEXITED(status)) sb_printf(&b, "gnuplot exited with status %d", WEXITSTATUS(status));
    else if (status != -1 && WIFSIGNALED(status)) sb_printf(&b, "gnuplot was killed by signal %d", WTERMSIG(status));
    else sb_puts(&b, "gnuplot could not be waited for");
    if (log >= 0) {
      char text[1200];
      ssize_t n = pread(log, text, sizeof text - 1, 0);
      if (n > 0) {
        text[n] = 0;
        char *s = text;
        while (*s == '\n' || *s == ' ') s++;
        size_t m = strlen(s);
        while (m && (s[m - 1] == '\n' || s[m - 1] == ' ')) s[--m] = 0;
        if (*s) sb_printf(&b, ":\n%s", s);
      }
    }
    *why = sb_take(&b);
  }
  if (log >= 0) close(log);
  return ok ? 0 : -1;
}

/* Draws one plan: writes its data and script, then runs gnuplot into a temporary picture renamed
 * over the target. gnuplot NULL: only the files. Returns 0 or 3. */
static int draw(const plan *pl, const pspec *ps, const char *gnuplot, mp_diags *d) {
  char *data = data_text(pl), *script = script_text(pl, ps);
  int st = 0;
  if (!data || write_atomic(pl->dat, data, strlen(data)) != 0) {
    perr(d, "--plot: cannot write %s: %s", pl->dat, strerror(errno));
    st = 3;
  } else if (write_atomic(pl->gp, script, strlen(script)) != 0) {
    perr(d, "--plot: cannot write %s: %s", pl->gp, strerror(errno));
    st = 3;
  }
  free(data);
  free(script);
  if (st || !gnuplot) return st;
  char *tmp = NULL;
  if (pl->out) {
    const char *b = base_name(pl->out);
    strbuf t = {0};
    sb_putn(&t, pl->out, (size_t)(b - pl->out));
    sb_printf(&t, ".%s.tmpXXXXXX", b);
    tmp = sb_take(&t);
    int fd = mkstemp(tmp);
    if (fd < 0) {
      perr(d, "--plot: cannot write %s: %s", pl->out, strerror(errno));
      free(tmp);
      return 3;
    }
    mode_t mask = umask(0);
    umask(mask);
    fchmod(fd, 0666 & ~mask);
    close(fd);
  }
  char *why = NULL;
  if (run_gnuplot(gnuplot, pl->gp, pl->dat, tmp ? tmp : "-", &why) != 0) {
    perr(d, "--plot: %s failed: %s", pl->out ? pl->out : "the terminal plot", why);
    st = 3;
  } else if (tmp) {
    struct stat sb;
    if (stat(tmp, &sb) != 0 || sb.st_size == 0) {
      perr(d, "--plot: gnuplot wrote nothing into %s", pl->out);
      st = 3;
    } else if (file_commit(tmp, pl->out) != 0) {
      perr(d, "--plot: cannot write %s: %s", pl->out, strerror(errno));
      st = 3;
    }
  }
  if (tmp) {
    if (st) unlink(tmp);
    free(tmp);
  }
  free(why);
  return st;
}

/* ---- plot_results --------------------------------------------------------------------------- */

static void list_items(strbuf *b, const mp_results *r) {
  int k = 0;
  for (int i = 0; i < r->tables.n; i++) {
    const mp_table *t = r->tables.v[i];
    for (int j = 0; j < t->cols.n; j++) {
      int dup = 0;
      for (int i2 = 0; i2 <= i && !dup; i2++)
        for (int j2 = 0; j2 < (i2 == i ? j : r->tables.v[i2]->cols.n) && !dup; j2++)
          dup = item_eq(r->tables.v[i2]->cols.v[j2].text, t->cols.v[j].text);
      if (dup) continue;
      sb_puts(b, k++ ? ", " : "");
      sb_puts(b, t->cols.v[j].text);
    }
  }
  if (!k) sb_puts(b, "none");
}

/* File names: one plan keeps the target; several get .N.KIND before the extension. For the
 * terminal, target is the temporary folder of the scripts and data. */
static void name_files(planvec *plans, const pspec *ps, const char *target) {
  for (int i = 0; i < plans->n; i++) {
    plan *pl = &plans->v[i];
    strbuf b = {0};
    if (ps->term == T_TERM) {
      sb_printf(&b, "%s/plot%d", target, i + 1);
    } else {
      char *stem = strip_ext(target);
      sb_puts(&b, stem);
      free(stem);
      if (plans->n > 1) sb_printf(&b, ".%d.%s", pl->section, pl->kind);
    }
    char *stem = sb_take(&b);
    strbuf o = {0};
    if (ps->term != T_TERM) {
      if (plans->n > 1) sb_printf(&o, "%s%s", stem, term_ext[ps->term]);
      else sb_puts(&o, target);
      pl->out = sb_take(&o);
    }
    sb_printf(&o, "%s.gp", stem);
    pl->gp = sb_take(&o);
    sb_printf(&o, "%s.dat", stem);
    pl->dat = sb_take(&o);
    free(stem);
  }
}

static void remove_tmpdir(const char *dir, const planvec *plans) {
  for (int i = 0; i < plans->n; i++) {
    unlink(plans->v[i].gp);
    unlink(plans->v[i].dat);
  }
  rmdir(dir);
}

int plot_results(const mp_results *r, const char *spec, const char *outdir, int quiet, mp_diags *d) {
  pspec ps;
  if (spec_parse(spec, &ps, d)) return 3;
  int nwords = ps.items.n + ps.px.n;
  int *found = xcalloc((size_t)nwords + 1, sizeof(int));
  planvec plans = {0};
  for (int i = 0; i < r->tables.n; i++) {
    plan pl;
    if (plan_table(r, r->tables.v[i], &ps, found, &pl)) vec_push(plans, pl);
    else plan_free(&pl);
  }
  if (nwords == 0) plan_pz(r, outdir, &plans, d, quiet);
  /* by section, the order of the file (pole-zero maps from files come last otherwise) */
  for (int i = 1; i < plans.n; i++)
    for (int k = i; k > 0 && plans.v[k - 1].section > plans.v[k].section; k--) {
      plan t = plans.v[k];
      plans.v[k] = plans.v[k - 1];
      plans.v[k - 1] = t;
    }
  int st = 0;
  for (int i = 0; i < nwords; i++)
    if (!found[i]) {
      strbuf b = {0};
      list_items(&b, r);
      if (i < ps.items.n && looks_like_file(ps.items.v[i]))
        perr(d, "--plot: cannot draw '%s': a plot file name ends in .svg, .png or .pdf (or is - for the terminal), "
                "and no printed item is called so (the items are: %s)", ps.items.v[i], sb_str(&b));
      else if (i < ps.items.n) perr(d, "--plot: no printed item '%s' (the items are: %s)", ps.items.v[i], sb_str(&b));
      else perr(d, "--plot: no table holds both '%s' and '%s' (the items are: %s)", ps.px.v[i - ps.items.n],
                ps.py.v[i - ps.items.n], sb_str(&b));
      sb_free(&b);
      st = 3;
    }
  free(found);
  if (!st && plans.n == 0) {
    perr(d, "--plot: nothing to plot: %s", r->tables.n ? "a static analysis gives one row, and no table has rows to draw"
                                                        : "no analysis produced a table");
    st = 3;
  }
  char *target = NULL;
  if (!st && ps.term == T_TERM) {
    const char *td = getenv("TMPDIR");
    target = path_join(td && *td ? td : "/tmp", "mpsim-plot.XXXXXX");
    if (!mkdtemp(target)) {
      perr(d, "--plot: cannot make a temporary folder %s: %s", target, strerror(errno));
      st = 3;
    }
  } else if (!st) {
    if (ps.target) {
      target = xstrdup(ps.target);
    } else {
      strbuf b = {0};
      sb_printf(&b, "%s.svg", r->stem);
      target = path_join(outdir, sb_str(&b));
      sb_free(&b);
    }
  }
  if (!st) {
    name_files(&plans, &ps, target);
    char *gnuplot = find_program("gnuplot");
    int *failed = xcalloc((size_t)plans.n, sizeof(int));
    for (int i = 0; i < plans.n; i++)
      if ((failed[i] = draw(&plans.v[i], &ps, gnuplot, d)) != 0) st = 3;
    if (!gnuplot) {
      perr(d, PLOT_GNUPLOT_MISSING);
      if (ps.term != T_TERM && plans.n) {
        mp_loc none = {NULL, 0, 0};
        diag_note(d, none, "the data and the script are written (%s, %s%s); once gnuplot is installed, run "
                  "'gnuplot %s' in that folder to draw %s",
                  plans.v[0].dat, plans.v[0].gp, plans.n > 1 ? " and the others" : "", base_name(plans.v[0].gp),
                  base_name(plans.v[0].out));
      }
      st = 3;
    } else if (!quiet && ps.term != T_TERM) {
      for (int i = 0; i < plans.n; i++)
        if (!failed[i])
          pnote(d, "plot written to %s (gnuplot script %s, data %s)", plans.v[i].out, plans.v[i].gp, plans.v[i].dat);
    }
    free(failed);
    free(gnuplot);
    if (ps.term == T_TERM) remove_tmpdir(target, &plans);
  }
  free(target);
  for (int i = 0; i < plans.n; i++) plan_free(&plans.v[i]);
  vec_free(plans);
  spec_free(&ps);
  return st;
}

/* ---- the progress line ---------------------------------------------------------------------- */

struct progress {
  FILE *f;
  int enabled;
  double delay, interval;
  double start, last;  /* monotonic seconds; start < 0 until the first update */
  int shown;           /* width of the line on the screen, 0 when nothing is shown */
};

static double mono_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + ts.tv_nsec * 1e-9;
}

progress *progress_new_stream(FILE *f, double delay, double interval) {
  progress *p = xcalloc(1, sizeof *p);
  p->f = f;
  p->enabled = f != NULL;
  p->delay = delay;
  p->interval = interval;
  p->start = -1;
  return p;
}

progress *progress_new(int enabled) {
  progress *p = progress_new_stream(stderr, 0.5, 0.1);
  p->enabled = enabled && isatty(fileno(stderr));
  return p;
}

void progress_update(progress *p, double t, double t0, double tf, long steps, long events) {
  if (!p || !p->enabled) return;
  double now = mono_now();
  if (p->start < 0) p->start = now;
  if (now - p->start < p->delay || (p->shown && now - p->last < p->interval)) return;
  p->last = now;
  double pct = tf > t0 ? 100 * (t - t0) / (tf - t0) : 100;
  if (!(pct >= 0)) pct = 0;
  if (pct > 100) pct = 100;
  char line[160], tb[40];
  snprintf(tb, sizeof tb, "%.6g s", t);
  int n = snprintf(line, sizeof line, "  t = %-13s %5.1f%%   %ld step%s   %ld event%s", tb, pct, steps,
                   steps == 1 ? "" : "s", events, events == 1 ? "" : "s");
  if (n < 0) return;
  if (n >= (int)sizeof line) n = (int)sizeof line - 1;
  /* overwrite the old line, padding when the new one is shorter */
  fprintf(p->f, "\r%s%*s", line, p->shown > n ? p->shown - n : 0, "");
  if (p->shown > n) fprintf(p->f, "\r%s", line);
  fflush(p->f);
  if (n > p->shown) p->shown = n;
}

void progress_done(progress *p) {
  if (!p) return;
  if (p->enabled && p->shown) {
    fprintf(p->f, "\r%*s\r", p->shown, "");
    fflush(p->f);
  }
  p->shown = 0;
  p->start = -1;
}

void progress_free(progress *p) {
  if (!p) return;
  progress_done(p);
  free(p);
}
