/* run.c — runs the analysis sections of a model in file order (analyses.md 2-5) and hands the
 * tables to the writers.
 *
 * A sweep (SWEEP, DC p = a, b, n) re-elaborates the model once per value with the parameter
 * overridden, so every parameter defined from it follows; the nominal model serves the other
 * sections. The *TR sections run here; *AC, *PZ, *TRA and *FRE in linear.c.
 */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "analysis.h"
#include "linear.h"
#include "plot.h"
#include "run.h"

static const char *col_unit(const char *u) { return u && *u ? u : NULL; }

/* The items a section prints: PRINT's, else every node, signal and variable. */
static m_item *section_items(const mp_model *m, const m_section *sec, int *n, arena *a) {
  if (sec->has_print) {
    *n = sec->print.n;
    return sec->print.v;
  }
  int cap = m->nodes.n + m->signals.n + m->defs.n + 1, k = 0;
  m_item *it = arena_alloc(a, sizeof(m_item) * (size_t)cap);
  for (int i = 1; i < m->nodes.n; i++) it[k++] = (m_item){m->nodes.v[i].name, NULL, x_var(m->pool, m->nodes.v[i].v), m->nodes.v[i].loc};
  for (int i = 0; i < m->signals.n; i++)
    it[k++] = (m_item){m->signals.v[i].name, m->signals.v[i].doc.unit, x_var(m->pool, m->signals.v[i].var), m->signals.v[i].loc};
  for (int i = 0; i < m->defs.n; i++)
    it[k++] = (m_item){m->defs.v[i].name, m->defs.v[i].doc.unit, x_var(m->pool, m->defs.v[i].var), m->defs.v[i].loc};
  *n = k;
  return it;
}

static mp_table *new_table(const m_section *sec, const char *kind, const char *label, const char *first_col,
                           const char *first_unit, const m_item *items, int nitems, const char *sweep, const char *sweep_unit) {
  mp_table *t = table_new(sec->index, kind, label);
  if (sweep) table_add_col(t, sweep, col_unit(sweep_unit));
  if (first_col) table_add_col(t, first_col, first_unit);
  for (int i = 0; i < nitems; i++) table_add_col(t, items[i].text, col_unit(items[i].unit));
  return t;
}

typedef struct runner {
  const run_input *in;
  mp_diags *d;
  mp_results *res;
  int status;
} runner;

/* Elaborates the model with one more override (a swept parameter), or returns the nominal one. */
static mp_model *model_with(runner *R, const char *name, double value) {
  if (!name) return R->in->model;
  const elab_opts *base = R->in->eopts;
  elab_opts o = *base;
  int n = base->ndefines;
  const char **names = xmalloc(sizeof(char *) * (size_t)(n + 1));
  const char **vals = xmalloc(sizeof(char *) * (size_t)(n + 1));
  char buf[40];
  snprintf(buf, sizeof buf, "%.17g", value);
  int k = 0;
  for (int i = 0; i < n; i++)
    if (!str_ieq(base->define_names[i], name)) {
      names[k] = base->define_names[i];
      vals[k++] = base->define_values[i];
    }
  names[k] = name;
  vals[k++] = buf;
  o.ndefines = k;
  o.define_names = names;
  o.define_values = vals;
  mp_model *m = elab_model(R->in->ast, &o, R->d);
  free(names);
  free(vals);
  return m;
}

static void release(runner *R, mp_model *m) {
  if (m != R->in->model) model_free(m);
}

/* A scratch table with the columns of dst, less the swept one in front. */
static mp_table *scratch_like(const mp_table *dst, int swept) {
  mp_table *t = table_new(dst->section, dst->kind, dst->label);
  for (int i = swept ? 1 : 0; i < dst->cols.n; i++) table_add_col(t, dst->cols.v[i].text, dst->cols.v[i].unit);
  return t;
}

/* Appends the rows of the scratch table src to dst, with the swept value in front when swept, adds
 * up the statistics and frees src. */
static void merge_rows(mp_table *dst, mp_table *src, int swept, double sv) {
  int nc = src->cols.n, nr = table_rows(src);
  double *row = xcalloc((size_t)nc + 2, sizeof(double));
  for (int r = 0; r < nr; r++) {
    int c = 0;
    if (swept) row[c++] = sv;
    memcpy(row + c, src->data.v + (size_t)r * (size_t)nc, sizeof(double) * (size_t)nc);
    table_add_row(dst, row);
  }
  free(row);
  mp_stats *a = &dst->stats, *b = &src->stats;
  a->steps += b->steps;
  a->rejected += b->rejected;
  a->newton_iters += b->newton_iters;
  a->factorizations += b->factorizations;
  a->residuals += b->residuals;
  a->events += b->events;
  a->wall_seconds += b->wall_seconds;
  for (int i = 0; i < src->event_times.n; i++) vec_push(dst->event_times, src->event_times.v[i]);
  for (int i = 0; i < src->slides.n; i++) {
    mp_slide sl = src->slides.v[i];
    sl.swept = swept;
    sl.sweep_value = sv;
    vec_push(dst->slides, sl);
    src->slides.v[i].text = NULL; /* now dst's */
  }
  if (src->failed && !dst->failed) {
    dst->failed = 1;
    dst->message = src->message;
    src->message = NULL;
  }
  table_free(src);
}

/* Runs the *TR section k of model m into the tables; sweep_value prefixes each row when swept. */
static void run_tr_once(runner *R, mp_model *m, int k, mp_table *dct, mp_table *trt, mp_table *fot, int swept,
                        double sweep_value) {
  const m_section *sec = &m->sections.v[k];
  /* the nominal model's system is formulated once; a swept model gets its own */
  int own = !(m == R->in->model && R->in->sys);
  mp_system *s = own ? form_build(m, R->d) : R->in->sys;
  if (!s) {
    R->status = 1;
    return;
  }
  mp_run run = {s, ls_new(s->n, s->colptr, s->rowind), R->d, R->in->quiet, R->in->rtol, R->in->atol, 0, NULL, 0};
  if (swept && sec->sweep_param >= 0) {
    run.sweep_name = m->params.v[sec->sweep_param].name;
    run.sweep_value = sweep_value;
  }
  arena a;
  arena_init(&a);
  int nitems;
  m_item *items = section_items(m, sec, &nitems, &a);
  item_prog *ip = items_compile(s, items, nitems);
  double *row = xcalloc((size_t)nitems + 3, sizeof(double));
  if (sec->dc && dct && !sec->dc_sweep) {
    double *x = xcalloc((size_t)s->n + 1, sizeof(double));
    char *msg = NULL;
    double t0 = sec->tr ? sec->t0 : 0;
    if (dc_solve(&run, t0, x, &dct->stats, &msg)) {
      dct->failed = 1;
      dct->message = msg;
      if (R->status < 2) R->status = 2;
    } else {
      items_eval(s, ip, t0, x, NULL);
      int c = 0;
      if (swept) row[c++] = sweep_value;
      memcpy(row + c, ip->out, sizeof(double) * (size_t)nitems);
      table_add_row(dct, row);
    }
    free(x);
  }
  if (sec->tr && trt && !trt->failed) {
    /* rows into scratch tables, then (with the swept value in front) into the section's */
    mp_table *tt = scratch_like(trt, swept);
    mp_table *ft = fot ? scratch_like(fot, swept) : NULL;
    item_prog *fp = fot ? items_compile(s, sec->fourier.v, sec->fourier.n) : NULL;
    int rc = tran_run(&run, sec, ip, tt, fp, ft);
    if (rc && run.sweep_name && tt->message) { /* which run of the SWEEP failed */
      strbuf b = {0};
      sb_printf(&b, "with %s = %g, %s", run.sweep_name, run.sweep_value, tt->message);
      free(tt->message);
      tt->message = sb_take(&b);
    }
    merge_rows(trt, tt, swept, sweep_value);
    if (ft) merge_rows(fot, ft, swept, sweep_value);
    items_free(fp);
    if (rc && R->status < 2) R->status = 2;
  }
  free(row);
  items_free(ip);
  arena_free(&a);
  ls_free(run.ls);
  if (own) form_free(s);
}

static void run_dc_sweep(runner *R, int k) {
  const mp_model *nom = R->in->model;
  const m_section *sec = &nom->sections.v[k];
  const m_param *p = &nom->params.v[sec->dc_param];
  int nitems;
  arena a;
  arena_init(&a);
  m_item *items = section_items(nom, sec, &nitems, &a);
  mp_table *t = new_table(sec, "dc", "static sweep", p->name, col_unit(p->doc.unit), items, nitems, NULL, NULL);
  vec_push(R->res->tables, t);
  for (int i = 0; i <= sec->dc_n && !t->failed; i++) {
    double v = sec->dc_from + (sec->dc_to - sec->dc_from) * i / sec->dc_n;
    mp_model *m = model_with(R, p->name, v);
    if (!m) {
      R->status = 1;
      break;
    }
    const m_section *ms = &m->sections.v[k];
    mp_system *s = form_build(m, R->d);
    if (!s) {
      R->status = 1;
      release(R, m);
      break;
    }
    mp_run run = {s, NULL, R->d, R->in->quiet || i > 0, R->in->rtol, R->in->atol, 0, NULL, 0};
    int ni;
    m_item *its = section_items(m, ms, &ni, &a);
    item_prog *ip = items_compile(s, its, ni);
    double *x = xcalloc((size_t)s->n + 1, sizeof(double)), *row = xcalloc((size_t)ni + 2, sizeof(double));
    char *msg = NULL;
    if (dc_solve(&run, ms->tr ? ms->t0 : 0, x, &t->stats, &msg)) {
      t->failed = 1;
      strbuf b = {0};
      sb_printf(&b, "at %s = %g: %s", p->name, v, msg);
      t->message = sb_take(&b);
      free(msg);
      if (R->status < 2) R->status = 2;
    } else {
      items_eval(s, ip, 0, x, NULL);
      row[0] = v;
      memcpy(row + 1, ip->out, sizeof(double) * (size_t)ni);
      table_add_row(t, row);
    }
    free(x);
    free(row);
    items_free(ip);
    form_free(s);
    release(R, m);
  }
  arena_free(&a);
}

static void run_tr_section(runner *R, int k) {
  const mp_model *nom = R->in->model;
  const m_section *sec = &nom->sections.v[k];
  if (sec->dc_sweep) {
    run_dc_sweep(R, k);
    return;
  }
  int nitems;
  arena a;
  arena_init(&a);
  m_item *items = section_items(nom, sec, &nitems, &a);
  const char *sw = sec->sweep_param >= 0 ? nom->params.v[sec->sweep_param].name : NULL;
  const char *swu = sec->sweep_param >= 0 ? nom->params.v[sec->sweep_param].doc.unit : NULL;
  mp_table *dct = NULL, *trt = NULL;
  if (sec->dc) {
    dct = new_table(sec, "dc", "static analysis", NULL, NULL, items, nitems, sw, swu);
    vec_push(R->res->tables, dct);
  }
  mp_table *fot = NULL;
  if (sec->tr) {
    trt = new_table(sec, "tr", "transient analysis", "time", "s", items, nitems, sw, swu);
    vec_push(R->res->tables, trt);
  }
  if (sec->tr && sec->fourier_n) {
    /* h, freq, then |item| and arg(item) per FOURIER item */
    fot = table_new(sec->index, "four", "Fourier analysis");
    if (sw) table_add_col(fot, sw, col_unit(swu));
    table_add_col(fot, "h", NULL);
    table_add_col(fot, "freq", "Hz");
    for (int i = 0; i < sec->fourier.n; i++) {
      strbuf b = {0};
      sb_printf(&b, "|%s|", sec->fourier.v[i].text);
      table_add_col(fot, sb_str(&b), col_unit(sec->fourier.v[i].unit));
      b.len = 0;
      sb_printf(&b, "arg(%s)", sec->fourier.v[i].text);
      table_add_col(fot, sb_str(&b), "deg");
      sb_free(&b);
    }
    vec_push(R->res->tables, fot);
  }
  if (!sw) {
    run_tr_once(R, (mp_model *)nom, k, dct, trt, fot, 0, 0);
  } else {
    for (int i = 0; i < sec->sweep_values.n; i++) {
      mp_model *m = model_with(R, sw, sec->sweep_values.v[i]);
      if (!m) {
        R->status = 1;
        break;
      }
      run_tr_once(R, m, k, dct, trt, fot, 1, sec->sweep_values.v[i]);
      release(R, m);
    }
  }
  arena_free(&a);
}

static int ensure_dir(const char *dir, mp_diags *d) {
  struct stat st;
  if (stat(dir, &st) == 0) {
    if (S_ISDIR(st.st_mode)) return 0;
    mp_loc none = {NULL, 0, 0};
    diag_error(d, none, "-o %s: not a folder", dir);
    return -1;
  }
  if (mkdir(dir, 0777) == 0) return 0;
  mp_loc none = {NULL, 0, 0};
  diag_error(d, none, "-o %s: cannot create the folder: %s", dir, strerror(errno));
  return -1;
}

int run_model(const run_input *in, mp_diags *d, FILE *out) {
  const mp_model *m = in->model;
  mp_results res;
  memset(&res, 0, sizeof res);
  res.title = m->title ? xstrdup(m->title) : NULL;
  const char *base = strrchr(m->file, '/');
  base = base ? base + 1 : m->file;
  size_t bl = strlen(base);
  res.stem = bl > 4 && str_ieq(base + bl - 4, ".dyn") ? xstrndup(base, bl - 4) : xstrdup(base);
  for (int i = 0; i < m->params.n; i++) {
    const m_param *p = &m->params.v[i];
    mp_param_info pi = {xstrdup(p->name), p->doc.unit ? xstrdup(p->doc.unit) : NULL,
                        p->doc.text ? xstrdup(p->doc.text) : NULL, p->value};
    vec_push(res.params, pi);
  }
  runner R = {in, d, &res, 0};
  for (int k = 0; k < m->sections.n && R.status != 1; k++) {
    const m_section *sec = &m->sections.v[k];
    int before = res.tables.n;
    switch (sec->kind) {
      case SEC_TR: run_tr_section(&R, k); break;
      case SEC_AC:
      case SEC_PZ:
      case SEC_TRA:
      case SEC_FRE: lin_section(in, d, &res, k, out, &R.status); break;
    }
    for (int i = before; i < res.tables.n; i++) {
      mp_table *t = res.tables.v[i];
      out_print_table(out, &res, t);
      if (t->failed) {
        mp_loc none = {NULL, 0, 0};
        diag_error(d, none, "section %d: %s", t->section, t->message ? t->message : "the analysis failed");
      }
    }
  }
  if (m->sections.n == 0 && !in->quiet) fprintf(out, "%s: no analysis section; the model is correct (see mpsim check)\n", m->file);
  if (in->outdir && R.status != 1) {
    if (ensure_dir(in->outdir, d) == 0) {
      char *path = NULL;
      for (int i = 0; i < res.tables.n; i++) {
        if (out_write_csv(in->outdir, &res, res.tables.v[i], &path)) {
          mp_loc none = {NULL, 0, 0};
          diag_error(d, none, "cannot write %s: %s", path ? path : in->outdir, strerror(errno));
          R.status = 3;
        }
        free(path);
        path = NULL;
      }
      if (out_write_json(in->outdir, &res, &path)) R.status = 3;
      free(path);
      path = NULL;
      if (in->dynast && out_write_dynast(in->outdir, &res, &path)) R.status = 3;
      free(path);
    } else {
      R.status = 3;
    }
  }
  if (in->plot && R.status != 1) {
    int ps = plot_results(&res, in->plot, in->outdir, in->quiet, d);
    if (ps > R.status) R.status = ps;
  }
  results_free(&res);
  return R.status == 1 ? 1 : R.status;
}
