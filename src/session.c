/* session.c — the public entry points of libmpsim (mpsim.h): options, loading a problem file
 * through parse and elaborate, and the `check` summary and `params` listing. */
#include <ctype.h>
#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "form.h"
#include "model.h"
#include "run.h"
#include "mpsim.h"

struct mp_session {
  mp_diags d;
  arena a;
  VEC(const char *) def_names;
  VEC(const char *) def_values;
  VEC(const char *) libdirs;
  ast_file *ast;
  mp_model *model;
  const char *path;
  elab_opts eopts;
  int printed;   /* diagnostics already printed */
  mp_system *sys;  /* the model's formulation, from the structural checks of the load */
};

mp_session *mp_session_new(void) {
  mp_session *s = xcalloc(1, sizeof *s);
  diag_init(&s->d);
  arena_init(&s->a);
  return s;
}

void mp_session_free(mp_session *s) {
  if (!s) return;
  form_free(s->sys);
  model_free(s->model);
  vec_free(s->def_names);
  vec_free(s->def_values);
  vec_free(s->libdirs);
  diag_free(&s->d);
  arena_free(&s->a);
  free(s);
}

int mp_session_define(mp_session *s, const char *arg) {
  const char *eq = strchr(arg, '=');
  mp_loc none = {NULL, 0, 0};
  size_t n = eq ? (size_t)(eq - arg) : 0;
  int ok = eq && n > 0 && (isalpha((unsigned char)arg[0]) || arg[0] == '_') && eq[1];
  for (size_t i = 0; ok && i < n; i++)
    if (!isalnum((unsigned char)arg[i]) && arg[i] != '_') ok = 0;
  if (!ok) {
    diag_error(&s->d, none, "-D expects name=value (a parameter name and a constant expression), found '%s'", arg);
    return MP_USAGE_ERROR;
  }
  for (int i = 0; i < s->def_names.n; i++)
    if (strlen(s->def_names.v[i]) == n && str_ieqn(s->def_names.v[i], arg, n)) {
      s->def_values.v[i] = arena_strdup(&s->a, eq + 1); /* the last -D wins */
      return MP_OK;
    }
  vec_push(s->def_names, arena_strndup(&s->a, arg, n));
  vec_push(s->def_values, arena_strdup(&s->a, eq + 1));
  return MP_OK;
}

void mp_session_add_libdir(mp_session *s, const char *dir) { vec_push(s->libdirs, arena_strdup(&s->a, dir)); }

/* Errors that all come from the command line (-D) make a usage error, not a model error. */
static int status_of_errors(const mp_session *s) {
  for (int i = 0; i < s->d.list.n; i++) {
    const mp_diag *g = &s->d.list.v[i];
    if (g->severity != DIAG_ERROR) continue;
    if (g->loc.src && strncmp(g->loc.src->name, "-D ", 3) != 0) return MP_MODEL_ERROR;
  }
  return MP_USAGE_ERROR;
}

static int load_source(mp_session *s, mp_source *src) {
  form_free(s->sys);
  s->sys = NULL;
  model_free(s->model);
  s->model = NULL;
  if (s->d.nerrors) return status_of_errors(s);
  s->ast = parse_source(src, 0, &s->a, &s->d);
  if (s->d.nerrors) return MP_MODEL_ERROR;
  elab_opts *o = &s->eopts;
  memset(o, 0, sizeof *o);
  o->ndefines = s->def_names.n;
  o->define_names = s->def_names.v;
  o->define_values = s->def_values.v;
  o->nlibdirs = s->libdirs.n;
  o->libdirs = s->libdirs.v;
  o->mpsim_path = getenv("MPSIM_PATH");
  s->model = elab_model(s->ast, o, &s->d);
  if (!s->model) return status_of_errors(s);
  /* the structural checks of the formulation belong to "is the model right" too */
  s->sys = form_build(s->model, &s->d);
  if (!s->sys) {
    model_free(s->model);
    s->model = NULL;
    return MP_MODEL_ERROR;
  }
  return MP_OK;
}

int mp_session_load(mp_session *s, const char *path) {
  s->path = arena_strdup(&s->a, path);
  mp_source *src = diag_read_source(&s->d, path);
  if (!src) {
    mp_loc none = {NULL, 0, 0};
    diag_error(&s->d, none, "cannot read '%s': %s", path, strerror(errno));
    return MP_USAGE_ERROR;
  }
  return load_source(s, src);
}

int mp_session_load_text(mp_session *s, const char *name, const char *text, size_t len) {
  s->path = arena_strdup(&s->a, name);
  return load_source(s, diag_add_source(&s->d, name, text, len));
}

void mp_session_print_diagnostics(mp_session *s, FILE *f) {
  s->printed = diag_print_from(&s->d, s->printed, f);
  if (s->d.suppressed && s->printed == s->d.list.n && s->d.nerrors >= DIAG_MAX_ERRORS) {
    fprintf(f, "mpsim: %d more error%s not shown\n", s->d.suppressed, s->d.suppressed == 1 ? "" : "s");
    s->d.suppressed = 0;
  }
}
int mp_session_error_count(const mp_session *s) { return s->d.nerrors + s->d.suppressed; }

/* ---- summary ------------------------------------------------------------------------------------ */

static void print_num(FILE *f, double v) {
  char buf[40];
  fmt_num(buf, sizeof buf, v);
  fputs(buf, f);
}

/* Prints up to `limit` names, then "...". */
static void name_list(FILE *f, int n, const char *(*name)(const mp_model *, int), const mp_model *m, int first) {
  int limit = 12;
  for (int i = first, k = 0; i < n; i++, k++) {
    if (k == limit) {
      fprintf(f, ", ... (%d more)", n - i);
      break;
    }
    fprintf(f, "%s%s", k ? ", " : ": ", name(m, i));
  }
}

static const char *node_name(const mp_model *m, int i) { return m->nodes.v[i].name; }
static const char *signal_name(const mp_model *m, int i) { return m->signals.v[i].name; }
static const char *def_name(const mp_model *m, int i) { return m->defs.v[i].name; }
static const char *sysvar_name(const mp_model *m, int i) { return m->sysvars.v[i].name; }

static void print_section(FILE *f, const mp_model *m, const m_section *sec) {
  fprintf(f, "  %d. *%s:", sec->index, sec_names[sec->kind]);
  const char *sep = " ";
  if (sec->dc_sweep) {
    fprintf(f, "%sDC sweep of %s from ", sep, m->params.v[sec->dc_param].name);
    print_num(f, sec->dc_from);
    fputs(" to ", f);
    print_num(f, sec->dc_to);
    fprintf(f, " (%d intervals)", sec->dc_n);
    sep = "; ";
  } else if (sec->dc) {
    fprintf(f, "%sstatic (DC)", sep);
    sep = "; ";
  }
  if (sec->tr) {
    fprintf(f, "%stransient from ", sep);
    print_num(f, sec->t0);
    fputs(" to ", f);
    print_num(f, sec->tf);
    fputs(" s", f);
    sep = "; ";
  }
  if (sec->kind == SEC_AC || sec->kind == SEC_FRE) {
    fprintf(f, "%s%s %s ", sep, sec->kind == SEC_AC ? "frequency response" : "frequency characteristic",
            sec->lin ? "linear" : "log");
    print_num(f, sec->f1);
    fputs(" to ", f);
    print_num(f, sec->f2);
    fputs(" Hz", f);
    if (sec->npoints) fprintf(f, ", %d points", sec->npoints);
    sep = "; ";
  }
  if (sec->kind == SEC_PZ) {
    fprintf(f, "%spoles and zeros", sep);
    sep = "; ";
  }
  if (sec->kind == SEC_TRA) {
    fprintf(f, "%s%s response from ", sep, sec->impulse ? "impulse" : "step");
    print_num(f, sec->t0);
    fputs(" to ", f);
    print_num(f, sec->tf);
    fputs(" s", f);
    sep = "; ";
  }
  if (sec->input >= 0) {
    fprintf(f, "%sinput %s", sep, m->elems.v[sec->input].name);
    sep = "; ";
  }
  if (sec->outputs.n) {
    fprintf(f, "%soutputs", sep);
    for (int i = 0; i < sec->outputs.n; i++) fprintf(f, "%s%s", i ? ", " : " ", sec->outputs.v[i].text);
  }
  if (sec->ic.n) fprintf(f, "%s%d initial value%s", sep, sec->ic.n, sec->ic.n == 1 ? "" : "s");
  if (sec->has_print) {
    fprintf(f, "%sprint", sep);
    if (sec->print_n) fprintf(f, "(%d)", sec->print_n);
    for (int i = 0; i < sec->print.n; i++) fprintf(f, "%s%s", i ? ", " : " ", sec->print.v[i].text);
  }
  if (sec->sweep_param >= 0) fprintf(f, "%ssweep of %s over %d values", sep, m->params.v[sec->sweep_param].name,
                                     sec->sweep_values.n);
  if (sec->fourier_n) fprintf(f, "%sFourier analysis, %d harmonics", sep, sec->fourier_n);
  fputc('\n', f);
}

void mp_session_print_summary(const mp_session *s, FILE *f) {
  const mp_model *m = s->model;
  if (!m) return;
  fprintf(f, "%s: %s\n", s->path ? s->path : "model", m->title ? m->title : "(no title)");
  fprintf(f, "  nodes       %d + reference", m->nodes.n - 1);
  name_list(f, m->nodes.n, node_name, m, 1);
  fputc('\n', f);
  int count[EL__COUNT] = {0};
  for (int i = 0; i < m->elems.n; i++) count[m->elems.v[i].type]++;
  fprintf(f, "  elements    %d", m->elems.n);
  for (int t = 0, k = 0; t < EL__COUNT; t++)
    if (count[t]) fprintf(f, "%s%s %d", k++ ? ", " : ": ", el_type_names[t], count[t]);
  fputc('\n', f);
  fprintf(f, "  signals     %d", m->signals.n);
  name_list(f, m->signals.n, signal_name, m, 0);
  fputc('\n', f);
  if (m->sysvars.n) {
    fprintf(f, "  SYSVARs     %d", m->sysvars.n);
    name_list(f, m->sysvars.n, sysvar_name, m, 0);
    fprintf(f, " (%d equation%s)\n", m->eqs.n, m->eqs.n == 1 ? "" : "s");
  }
  fprintf(f, "  variables   %d", m->defs.n);
  name_list(f, m->defs.n, def_name, m, 0);
  fputc('\n', f);
  int ntop = 0;
  for (int i = 0; i < m->params.n; i++) ntop += m->params.v[i].top;
  fprintf(f, "  parameters  %d", ntop);
  for (int i = 0, k = 0; i < m->params.n; i++) {
    const m_param *p = &m->params.v[i];
    if (!p->top) continue;
    if (k == 12) {
      fputs(", ...", f);
      break;
    }
    fprintf(f, "%s%s = ", k++ ? ", " : ": ", p->name);
    print_num(f, p->value);
    if (p->doc.unit) fprintf(f, " [%s]", p->doc.unit);
  }
  fputc('\n', f);
  if (m->ninstances) fprintf(f, "  instances   %d submodel call%s\n", m->ninstances, m->ninstances == 1 ? "" : "s");
  if (m->nufns) fprintf(f, "  functions   %d\n", m->nufns);
  fprintf(f, "  analyses    %d\n", m->sections.n);
  for (int i = 0; i < m->sections.n; i++) print_section(f, m, &m->sections.v[i]);
}

void mp_session_print_params(const mp_session *s, FILE *f) {
  const mp_model *m = s->model;
  if (!m) return;
  int w = 4;
  for (int i = 0; i < m->params.n; i++) {
    int l = (int)strlen(m->params.v[i].name);
    if (l > w) w = l;
  }
  fprintf(f, "%-*s  %-14s %-10s %s\n", w, "name", "value", "unit", "description");
  for (int i = 0; i < m->params.n; i++) {
    const m_param *p = &m->params.v[i];
    char num[40];
    fmt_num(num, sizeof num, p->value);
    char unit[64];
    snprintf(unit, sizeof unit, "[%s]", p->doc.unit ? p->doc.unit : "");
    fprintf(f, "%-*s  %-14s %-10s %s%s\n", w, p->name, num, p->doc.unit ? unit : "", p->doc.text ? p->doc.text : "",
            p->overridden ? " (set with -D)" : "");
  }
}

int mp_session_print_equations(mp_session *s, FILE *f) {
  if (!s->model) return MP_MODEL_ERROR;
  if (!s->sys) return MP_MODEL_ERROR;
  form_print(s->sys, f);
  return MP_OK;
}

int mp_session_run(mp_session *s, const mp_run_options *o, FILE *out) {
  if (!s->model) return MP_MODEL_ERROR;
  run_input in = {s->ast, &s->eopts, s->model, s->sys, o->outdir, o->dynast, o->quiet, o->rtol, o->atol, o->plot};
  return run_model(&in, &s->d, out);
}
