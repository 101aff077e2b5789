/* test_elab.c — unit tests of the elaborator (src/elab.c, language.md sections 3-5): parameter
 * folding, statement order, -D overrides, variables and parameters, the bare-element-name rule,
 * nested submodels and their hierarchical names, the standard library, signals, analysis
 * sections, the error cases with their lines, and every course case of tests/cases.
 *
 * Run from the repository root: the course cases are read from "tests/cases".
 */
#include <dirent.h>
#include <sys/stat.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "test.h"

/* ---- helpers -------------------------------------------------------------------------------- */

typedef struct efix {
  mp_diags d;
  arena a;
  ast_file *f;
  mp_model *m;
} efix;

/* Parses and elaborates text (named unit_mem/t.dyn, a folder that does not exist, so no library
 * file is found next to it). m is NULL after parse or elaboration errors. */
static mp_model *el_opts(efix *x, const char *text, const elab_opts *o) {
  diag_init(&x->d);
  arena_init(&x->a);
  mp_source *src = diag_add_source(&x->d, "unit_mem/t.dyn", text, strlen(text));
  x->f = parse_source(src, 0, &x->a, &x->d);
  x->m = NULL;
  if (x->d.nerrors == 0) x->m = elab_model(x->f, o, &x->d);
  return x->m;
}

static mp_model *el(efix *x, const char *text) {
  elab_opts o;
  memset(&o, 0, sizeof o);
  return el_opts(x, text, &o);
}

static void el_free(efix *x) {
  model_free(x->m);
  arena_free(&x->a);
  diag_free(&x->d);
}

static int has_err(const mp_diags *d, const char *sub) {
  for (int i = 0; i < d->list.n; i++)
    if (d->list.v[i].severity == DIAG_ERROR && strstr(d->list.v[i].msg, sub)) return 1;
  return 0;
}

static int has_err_at(const mp_diags *d, int line, const char *sub) {
  for (int i = 0; i < d->list.n; i++) {
    const mp_diag *g = &d->list.v[i];
    if (g->severity == DIAG_ERROR && g->loc.line == line && (!sub || strstr(g->msg, sub))) return 1;
  }
  return 0;
}

static int find_param(const mp_model *m, const char *name) {
  for (int i = 0; m && i < m->params.n; i++)
    if (strcmp(m->params.v[i].name, name) == 0) return i;
  return -1;
}

static double param_value(const mp_model *m, const char *name) {
  int i = find_param(m, name);
  return i < 0 ? NAN : m->params.v[i].value;
}

static int find_elem(const mp_model *m, const char *name) {
  for (int i = 0; m && i < m->elems.n; i++)
    if (strcmp(m->elems.v[i].name, name) == 0) return i;
  return -1;
}

static int find_node(const mp_model *m, const char *name) {
  for (int i = 0; m && i < m->nodes.n; i++)
    if (strcmp(m->nodes.v[i].name, name) == 0) return i;
  return -1;
}

static int find_signal(const mp_model *m, const char *name) {
  for (int i = 0; m && i < m->signals.n; i++)
    if (strcmp(m->signals.v[i].name, name) == 0) return i;
  return -1;
}

static int find_def(const mp_model *m, const char *name) {
  for (int i = 0; m && i < m->defs.n; i++)
    if (strcmp(m->defs.v[i].name, name) == 0) return i;
  return -1;
}

/* x printed with the model's variable names, in a rotating static buffer. */
static char pr_buf[8][512];
static int pr_next;
static const char *pr(const mp_model *m, const xnode *x) {
  char *out = pr_buf[pr_next++ % 8];
  if (!m || !x) {
    snprintf(out, 512, "(none)");
    return out;
  }
  strbuf b = {0};
  x_print(m->pool, x, &b, model_xname, (void *)m);
  snprintf(out, 512, "%s", sb_str(&b));
  sb_free(&b);
  return out;
}

/* The printed body of variable definition `name`. */
static const char *def_text(const mp_model *m, const char *name) {
  int i = find_def(m, name);
  return pr(m, i < 0 ? NULL : m->defs.v[i].x);
}

/* ---- parameters and definitions ------------------------------------------------------------- */

static void test_parameters_fold(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nk = 15.8k;\nc = 1/k;\ng = 9.81; m = 2; w = m*g;\nq = 2pi;\n");
  CHECK(m != NULL);
  CHECK(param_value(m, "k") == 15800);
  CHECK(param_value(m, "c") == 1.0 / 15800);
  CHECK_NEAR(param_value(m, "w"), 19.62, 1e-12, 0);
  CHECK(param_value(m, "q") == 2 * 3.14159265358979323846);
  CHECK(m && m->defs.n == 0);
  int i = find_param(m, "k");
  CHECK(i >= 0 && m->params.v[i].top == 1);
  CHECK(i >= 0 && m->params.v[i].overridden == 0);
  CHECK(i >= 0 && m->params.v[i].loc.line == 2);
  el_free(&x);
}

static void test_order_independence(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nc = 1/k;\nmass > C Ay = mm;\nk = 15.8k;\nmm = 2*c;\n");
  CHECK(m != NULL);
  CHECK(param_value(m, "c") == 1.0 / 15800);
  CHECK(param_value(m, "mm") == 2.0 / 15800);
  int e = find_elem(m, "mass");
  CHECK(e >= 0);
  CHECK(e >= 0 && m->elems.v[e].value && m->elems.v[e].value->kind == X_NUM);
  CHECK(e >= 0 && m->elems.v[e].value && m->elems.v[e].value->num == 2.0 / 15800);
  el_free(&x);
}

static void test_param_doc(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nm = 2; ::[kg] mass\n");
  int i = find_param(m, "m");
  CHECK(i >= 0);
  CHECK(i >= 0 && m->params.v[i].doc.unit && strcmp(m->params.v[i].doc.unit, "kg") == 0);
  CHECK(i >= 0 && m->params.v[i].doc.text && strcmp(m->params.v[i].doc.text, "mass") == 0);
  el_free(&x);
}

static void test_define_override(void) {
  const char *names[] = {"k"};
  const char *values[] = {"2*10"};
  elab_opts o;
  memset(&o, 0, sizeof o);
  o.ndefines = 1;
  o.define_names = names;
  o.define_values = values;
  efix x;
  mp_model *m = el_opts(&x, "*SYSTEM;\nc = 1/k;\nk = 15.8k;\nd = c*4;\n", &o);
  CHECK(m != NULL);
  CHECK(param_value(m, "k") == 20);
  CHECK(param_value(m, "c") == 1.0 / 20);
  CHECK(param_value(m, "d") == 4.0 / 20);
  int i = find_param(m, "k");
  CHECK(i >= 0 && m->params.v[i].overridden == 1);
  i = find_param(m, "c");
  CHECK(i >= 0 && m->params.v[i].overridden == 0);
  el_free(&x);
}

static void test_define_case_insensitive(void) {
  const char *names[] = {"MASS"};
  const char *values[] = {"3"};
  elab_opts o;
  memset(&o, 0, sizeof o);
  o.ndefines = 1;
  o.define_names = names;
  o.define_values = values;
  efix x;
  mp_model *m = el_opts(&x, "*SYSTEM;\nmass = 1;\nw = mass*2;\n", &o);
  CHECK(m != NULL);
  CHECK(param_value(m, "mass") == 3);
  CHECK(param_value(m, "w") == 6);
  el_free(&x);
}

static void test_define_unknown_name(void) {
  const char *names[] = {"nosuch"};
  const char *values[] = {"1"};
  elab_opts o;
  memset(&o, 0, sizeof o);
  o.ndefines = 1;
  o.define_names = names;
  o.define_values = values;
  efix x;
  mp_model *m = el_opts(&x, "*SYSTEM;\nk = 1;\n", &o);
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err(&x.d, "nosuch"));
  el_free(&x);
}

static void test_define_of_variable(void) {
  const char *names[] = {"omega"};
  const char *values[] = {"1"};
  elab_opts o;
  memset(&o, 0, sizeof o);
  o.ndefines = 1;
  o.define_names = names;
  o.define_values = values;
  efix x;
  mp_model *m = el_opts(&x, "*SYSTEM;\nomega = 20 + 40*time;\n", &o);
  CHECK(m == NULL);
  CHECK(has_err(&x.d, "omega"));
  CHECK(has_err(&x.d, "not a parameter"));
  el_free(&x);
}

static void test_define_reaches_call_parameter(void) {
  const char *names[] = {"kk"};
  const char *values[] = {"6"};
  elab_opts o;
  memset(&o, 0, sizeof o);
  o.ndefines = 1;
  o.define_names = names;
  o.define_values = values;
  efix x;
  mp_model *m = el_opts(&x, "*SYSTEM;\nkk = 4;\nE1 > E A = 1;\nI1 > @Int A, y / c = kk/2;\n", &o);
  CHECK(m != NULL);
  CHECK(param_value(m, "I1.c") == 3);
  el_free(&x);
}

static void test_variables_versus_parameters(void) {
  efix x;
  mp_model *m = el(&x,
                   "*SYSTEM;\n"
                   "F1 > J Ay = -3.5;\nF2 > J Ay = 1;\nmass > C Ay = 1;\n"
                   "Fsum = F1 + F2;\n"
                   "omega = 20 + 40*time;\n"
                   "P = V.mass*I.mass;\n"
                   "k = 2;\n");
  CHECK(m != NULL);
  CHECK(find_def(m, "Fsum") >= 0);
  CHECK(find_def(m, "omega") >= 0);
  CHECK(find_def(m, "P") >= 0);
  CHECK(find_param(m, "Fsum") < 0);
  CHECK(find_param(m, "omega") < 0);
  CHECK(find_param(m, "k") >= 0);
  CHECK(find_def(m, "k") < 0);
  CHECK_STR(def_text(m, "Fsum"), "-I.F1-I.F2");
  CHECK_STR(def_text(m, "omega"), "20+40*time");
  CHECK_STR(def_text(m, "P"), "Ay*I.mass");
  int d = find_def(m, "omega");
  CHECK(d >= 0 && m->vars.v[m->defs.v[d].var].kind == MV_DEF);
  el_free(&x);
}

static void test_bare_element_name(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nF1 > J Ay = -3.5;\nmass > C Ay = 1;\nP = F1;\nQ = 2*F1;\n");
  CHECK(m != NULL);
  CHECK_STR(def_text(m, "P"), "-I.F1");
  CHECK_STR(def_text(m, "Q"), "-2*I.F1");
  el_free(&x);
}

static void test_element_across_variable(void) {
  efix x;
  mp_model *m = el(&x,
                   "*SYSTEM;\nE1 > E A = 1;\ne > L A-B = 1;\nG1 > G B = 1;\n"
                   "s = V.e;\nds = VD.e;\nvb = B;\ni = I.e + ID.e;\n");
  CHECK(m != NULL);
  CHECK_STR(def_text(m, "s"), "A-B");
  CHECK_STR(def_text(m, "ds"), "VD.A-VD.B");
  CHECK_STR(def_text(m, "vb"), "B");
  CHECK_STR(def_text(m, "i"), "I.e+ID.e");
  /* a pole at the reference reads 0 */
  el_free(&x);
  m = el(&x, "*SYSTEM;\nE1 > E 0-A = 1;\ns = V.E1;\n");
  CHECK(m != NULL);
  CHECK_STR(def_text(m, "s"), "-A");
  el_free(&x);
}

static void test_digit_node(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E 2 = 1;\nG1 > G 2-3 = 1;\nG2 > G 3 = 1;\nx = V.3*time;\n");
  CHECK(m != NULL);
  CHECK(find_node(m, "2") > 0);
  CHECK(find_node(m, "3") > 0);
  CHECK(m && m->nodes.n == 3);
  CHECK_STR(def_text(m, "x"), "3*time");
  el_free(&x);
}

static void test_case_insensitive_names(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nFRIC > G Ax = 1;\nE1 > E ax = 1;\nP = V.fric*I.Fric;\n");
  CHECK(m != NULL);
  CHECK(find_elem(m, "FRIC") >= 0);
  CHECK(find_node(m, "Ax") > 0);
  CHECK(m && m->nodes.n == 2); /* Ax and ax are one node */
  CHECK_STR(def_text(m, "P"), "Ax*I.FRIC");
  el_free(&x);
}

static void test_sysvar_equations(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nSYSVAR x, y;\nx = y^2;\n0 = VD.y + y - 1;\n");
  CHECK(m != NULL);
  CHECK(m && m->sysvars.n == 2);
  CHECK(m && m->eqs.n == 2);
  CHECK(m && m->defs.n == 0);
  CHECK(m && m->params.n == 0);
  if (m && m->eqs.n == 2) {
    CHECK_STR(pr(m, m->eqs.v[0].x), "x-y^2");
    CHECK_STR(pr(m, m->eqs.v[1].x), "-(VD.y+y-1)"); /* lhs - rhs */
  }
  el_free(&x);
}

static void test_implicit_equation_forms(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nSYSVAR v;\nm = 2; b = 3; F = 1;\nm*VD.v = F - b*v;\n");
  CHECK(m != NULL);
  CHECK(m && m->eqs.n == 1);
  if (m && m->eqs.n == 1) CHECK_STR(pr(m, m->eqs.v[0].x), "2*VD.v-(1-3*v)");
  el_free(&x);
}

static void test_user_functions(void) {
  efix x;
  mp_model *m = el(&x,
                   "*SYSTEM;\ntf = 2; vmax = 10;\nv /tab/ 0,0, tf/2,vmax, tf,0;\n"
                   "dryf /LIN/ B=10, L=-1, U=1, SL=0, SU=0;\np /POL/ 1, 2, 3;\n"
                   "DRIVER > E Ax = v(time);\nF > J Ax = dryf(Ax) + p(Ax);\n");
  CHECK(m != NULL);
  CHECK(m && m->nufns == 3);
  if (m && m->nufns == 3) {
    const xufn *t = xpool_ufn(m->pool, 0);
    CHECK(t->kind == UFN_TAB);
    CHECK(t->n == 3);
    CHECK(t->x[1] == 1);
    CHECK(t->y[1] == 10);
    const xufn *l = xpool_ufn(m->pool, 1);
    CHECK(l->kind == UFN_LIN);
    CHECK(l->b == 10);
    CHECK(l->l == -1);
    CHECK(l->u == 1);
    CHECK(l->sl == 0);
    CHECK(l->a == 0);
    const xufn *q = xpool_ufn(m->pool, 2);
    CHECK(q->kind == UFN_POL);
    CHECK(q->n == 3);
    CHECK(q->c[2] == 3);
  }
  el_free(&x);
}

/* ---- submodels -------------------------------------------------------------------------------- */

static const char *nested_defs =
    "Inner a, b / k = 1;\n"
    "L a-b = 1/k;\n"
    "EO@;\n"
    "Outer p, q / k2 = 2;\n"
    "X > @Inner p, m / k = k2;\n"
    "G m-q = 1;\n"
    "EO@;\n";

static void test_nested_names(void) {
  char text[1024];
  snprintf(text, sizeof text,
           "%s*SYSTEM;\nO1 > @Outer N1, 0 / k2 = 4;\nE1 > E N1 = 1;\n*TR;\nTR 0 1;\nPRINT V.O1.G, I.O1.X.L;\n",
           nested_defs);
  efix x;
  mp_model *m = el(&x, text);
  CHECK(m != NULL);
  CHECK(find_elem(m, "O1.X.L") >= 0);
  CHECK(find_elem(m, "O1.G") >= 0);
  CHECK(find_elem(m, "E1") >= 0);
  CHECK(find_node(m, "N1") > 0);
  CHECK(find_node(m, "O1.m") > 0);
  CHECK(m && m->nodes.n == 3);
  CHECK(m && m->ninstances == 2);
  CHECK(param_value(m, "O1.k2") == 4);
  CHECK(param_value(m, "O1.X.k") == 4);
  int p = find_param(m, "O1.X.k");
  CHECK(p >= 0 && m->params.v[p].top == 0);
  int e = find_elem(m, "O1.X.L");
  CHECK(e >= 0 && m->elems.v[e].type == EL_L);
  CHECK(e >= 0 && m->elems.v[e].n[0] == find_node(m, "N1"));
  CHECK(e >= 0 && m->elems.v[e].n[1] == find_node(m, "O1.m"));
  CHECK(e >= 0 && m->elems.v[e].value && m->elems.v[e].value->num == 0.25);
  e = find_elem(m, "O1.G");
  CHECK(e >= 0 && m->elems.v[e].n[0] == find_node(m, "O1.m"));
  CHECK(e >= 0 && m->elems.v[e].n[1] == 0);
  /* V.O1.G and I.O1.X.L from an analysis section */
  CHECK(m && m->sections.n == 1 && m->sections.v[0].print.n == 2);
  if (m && m->sections.n == 1 && m->sections.v[0].print.n == 2) {
    CHECK_STR(pr(m, m->sections.v[0].print.v[0].x), "O1.m");
    CHECK_STR(m->sections.v[0].print.v[0].text, "V.O1.G");
    CHECK_STR(pr(m, m->sections.v[0].print.v[1].x), "I.O1.X.L");
  }
  el_free(&x);
}

static void test_nested_default_parameters(void) {
  char text[1024];
  snprintf(text, sizeof text, "%s*SYSTEM;\nO1 > @Outer N1, 0;\nE1 > E N1 = 1;\n", nested_defs);
  efix x;
  mp_model *m = el(&x, text);
  CHECK(m != NULL);
  CHECK(param_value(m, "O1.k2") == 2);
  CHECK(param_value(m, "O1.X.k") == 2);
  el_free(&x);
}

static void test_instance_name_from_system_definition(void) {
  /* language.md 4.4: internal names are reached from outside as instance.name; 3.1: statement
     order does not matter. A system definition reads V.O1.G. */
  char text[1024];
  snprintf(text, sizeof text, "%s*SYSTEM;\nO1 > @Outer N1, 0 / k2 = 4;\nE1 > E N1 = 1;\ns = V.O1.G;\n",
           nested_defs);
  efix x;
  mp_model *m = el(&x, text);
  CHECK(m != NULL);
  CHECK(x.d.nerrors == 0);
  CHECK_STR(def_text(m, "s"), "O1.m");
  el_free(&x);
  /* the same through a signal of the standard integrator, read by an element */
  m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nBI > @Int A, xA;\nG1 > G A = 1;\nJ1 > J A = V.BI.BI;\n");
  CHECK(m != NULL);
  el_free(&x);
}

static void test_standard_library(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E Ay = 1;\nI1 > @Int Ay, y;\nD1 > @Dif Ay, z / 2;\n");
  CHECK(m != NULL);
  int e = find_elem(m, "I1.BI");
  CHECK(e >= 0 && m->elems.v[e].type == EL_BI);
  e = find_elem(m, "D1.BD");
  CHECK(e >= 0 && m->elems.v[e].type == EL_BD);
  CHECK(param_value(m, "I1.c") == 1);
  CHECK(param_value(m, "D1.c") == 2);
  CHECK(find_signal(m, "y") >= 0);
  CHECK(find_signal(m, "z") >= 0);
  e = find_elem(m, "I1.BI");
  CHECK(e >= 0 && m->elems.v[e].out == find_signal(m, "y"));
  CHECK(e >= 0 && m->elems.v[e].value && strcmp(pr(m, m->elems.v[e].value), "Ay") == 0);
  el_free(&x);
}

static void test_local_definition_shadows_stdlib(void) {
  efix x;
  mp_model *m = el(&x,
                   "Int in, out / c = 1;\nBS out = 10*c*in;\nEO@;\n"
                   "*SYSTEM;\nE1 > E Ay = 1;\nI1 > @Int Ay, y;\n");
  CHECK(m != NULL);
  CHECK(find_elem(m, "I1.BS") >= 0);
  CHECK(find_elem(m, "I1.BI") < 0);
  int e = find_elem(m, "I1.BS");
  CHECK(e >= 0 && m->elems.v[e].value && strcmp(pr(m, m->elems.v[e].value), "10*Ay") == 0);
  el_free(&x);
}

static void test_call_signal_and_inner_block(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C Ax = 1;\nBI > @Int Ax, xA;\n");
  CHECK(m != NULL);
  int s = find_signal(m, "xA");
  CHECK(s >= 0);
  int e = find_elem(m, "BI.BI");
  CHECK(e >= 0);
  CHECK(s >= 0 && e >= 0 && m->signals.v[s].elem == e);
  CHECK(e >= 0 && m->elems.v[e].out == s);
  CHECK(e >= 0 && m->elems.v[e].i == -1); /* a block has no through variable */
  CHECK(param_value(m, "BI.c") == 1);
  el_free(&x);
}

static void test_call_positional_parameter(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E f = 1;\nBI > @Int f, phi / 2pi;\n");
  CHECK(m != NULL);
  CHECK(param_value(m, "BI.c") == 2 * 3.14159265358979323846);
  int e = find_elem(m, "BI.BI");
  CHECK(e >= 0 && m->elems.v[e].value && strcmp(pr(m, m->elems.v[e].value), "6.283185307179586*f") == 0);
  el_free(&x);
}

static void test_call_expression_actual(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nF = 2; mm = 4;\nE1 > E Ay = 1;\nI1 > @Int (F/mm), v;\nI2 > @Int abs(Ay), path;\n");
  CHECK(m != NULL);
  int e = find_elem(m, "I1.BI");
  CHECK(e >= 0 && m->elems.v[e].value && m->elems.v[e].value->num == 0.5);
  e = find_elem(m, "I2.BI");
  CHECK(e >= 0 && strcmp(pr(m, m->elems.v[e].value), "abs(Ay)") == 0);
  el_free(&x);
}

static void test_terminal_kinds(void) {
  /* a node terminal (pole of a physical element) connects to the caller's node; a block output
     terminal becomes the caller's signal */
  efix x;
  mp_model *m = el(&x,
                   "Spring a, b, f / k = 1;\nL a-b = 1/k;\nBS f = k*V.L;\nEO@;\n"
                   "*SYSTEM;\nE1 > E A = 1;\nS1 > @Spring A, 0, force / k = 10;\n");
  CHECK(m != NULL);
  int e = find_elem(m, "S1.L");
  CHECK(e >= 0 && m->elems.v[e].n[0] == find_node(m, "A"));
  CHECK(e >= 0 && m->elems.v[e].n[1] == 0);
  CHECK(find_signal(m, "force") >= 0);
  CHECK(find_signal(m, "S1.f") < 0);
  e = find_elem(m, "S1.BS");
  CHECK(e >= 0 && strcmp(pr(m, m->elems.v[e].value), "10*A") == 0);
  CHECK(m && m->nodes.n == 2);
  el_free(&x);
}

/* ---- analysis sections ---------------------------------------------------------------------------- */

static void test_print_items_text_and_unit(void) {
  efix x;
  mp_model *m = el(&x,
                   "*SYSTEM;\n"
                   "mass > C Ax = 1;\n"
                   "F1 > J Ax = 1;\n"
                   "BI1 yA = Ax; :[m] position\n"
                   "Fs = F1*2; ::[N] force\n"
                   "*TR; TR 0 1;\n"
                   "PRINT(50) yA, Fs, VD.Ax, F1; :[N] applied\n");
  CHECK(m != NULL);
  CHECK(m && m->sections.n == 1);
  if (!m || m->sections.n != 1) {
    el_free(&x);
    return;
  }
  const m_section *s = &m->sections.v[0];
  CHECK(s->print_n == 50);
  CHECK(s->has_print == 1);
  CHECK(s->print.n == 4);
  if (s->print.n == 4) {
    CHECK_STR(s->print.v[0].text, "yA");
    CHECK_STR(s->print.v[0].unit, "m");
    CHECK_STR(s->print.v[1].text, "Fs");
    CHECK_STR(s->print.v[1].unit, "N");
    CHECK_STR(s->print.v[2].text, "VD.Ax");
    CHECK(s->print.v[2].unit == NULL);
    CHECK_STR(pr(m, s->print.v[2].x), "VD.Ax");
    CHECK_STR(s->print.v[3].unit, "N");
    CHECK_STR(pr(m, s->print.v[3].x), "-I.F1");
  }
  el_free(&x);
}

static void test_call_output_signal_unit(void) {
  /* `BI > @Int Ax, xA; :[m] position` documents the signal xA (language.md 1: the output signal
     of a call), so PRINT xA has the unit m */
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C Ax = 1;\nBI > @Int Ax, xA; :[m] position\n*TR; TR 0 1;\nPRINT xA;\n");
  CHECK(m != NULL);
  int s = find_signal(m, "xA");
  CHECK(s >= 0 && m->signals.v[s].doc.unit && strcmp(m->signals.v[s].doc.unit, "m") == 0);
  CHECK(m && m->sections.n == 1 && m->sections.v[0].print.n == 1);
  if (m && m->sections.n == 1 && m->sections.v[0].print.n == 1) {
    CHECK_STR(m->sections.v[0].print.v[0].text, "xA");
    CHECK_STR(m->sections.v[0].print.v[0].unit, "m");
  }
  el_free(&x);
}

static void test_tr_section_values(void) {
  efix x;
  mp_model *m = el(&x,
                   "*SYSTEM;\ntf = 2; p = 1;\nmass > C Ax = p;\nF1 > J Ax = 1;\n"
                   "*TR;\nDC p = 0, 1, 10;\nTR 0 tf;\nSWEEP p = 0, 1, 5 LIN;\nOPT rtol = 1e-8, maxord = 3;\n"
                   "FOURIER (1, 3) Ax;\n"
                   "*TR;\nDC;\nSWEEP p = 1, 2, 3;\n");
  CHECK(m != NULL);
  CHECK(m && m->sections.n == 2);
  if (!m || m->sections.n != 2) {
    el_free(&x);
    return;
  }
  const m_section *s = &m->sections.v[0];
  CHECK(s->kind == SEC_TR);
  CHECK(s->index == 1);
  CHECK(s->dc == 1);
  CHECK(s->dc_sweep == 1);
  CHECK(s->dc_param == find_param(m, "p"));
  CHECK(s->dc_from == 0);
  CHECK(s->dc_to == 1);
  CHECK(s->dc_n == 10);
  CHECK(s->tr == 1);
  CHECK(s->t0 == 0);
  CHECK(s->tf == 2);
  CHECK(s->sweep_param == find_param(m, "p"));
  CHECK(s->sweep_values.n == 5);
  CHECK(s->sweep_values.n == 5 && s->sweep_values.v[1] == 0.25);
  CHECK(s->sweep_values.n == 5 && s->sweep_values.v[4] == 1);
  CHECK(s->opt_set[OPT_RTOL] == 1);
  CHECK(s->opt[OPT_RTOL] == 1e-8);
  CHECK(s->opt_set[OPT_MAXORD] == 1);
  CHECK(s->opt[OPT_MAXORD] == 3);
  CHECK(s->opt_set[OPT_ATOL] == 0);
  CHECK(s->fourier_n == 3);
  CHECK(s->fourier_T == 1);
  CHECK(s->fourier.n == 1);
  s = &m->sections.v[1];
  CHECK(s->dc == 1);
  CHECK(s->dc_sweep == 0);
  CHECK(s->tr == 0);
  CHECK(s->sweep_values.n == 3);
  CHECK(s->sweep_values.n == 3 && s->sweep_values.v[2] == 3);
  el_free(&x);
}

static void test_ac_section_values(void) {
  efix x;
  mp_model *m = el(&x,
                   "*SYSTEM;\nsrc > E A = 1;\nR1 > R A-B = 1;\nC1 > C B = 1;\n"
                   "*AC;\nINPUT src;\nOUTPUT V.C1, I.R1;\nAC 0.1 10 21;\n"
                   "*TRA;\nINPUT src;\nOUTPUT B;\nTRA 0 5 20;\nIMPULSE;\n");
  CHECK(m != NULL);
  CHECK(m && m->sections.n == 2);
  if (!m || m->sections.n != 2) {
    el_free(&x);
    return;
  }
  const m_section *s = &m->sections.v[0];
  CHECK(s->kind == SEC_AC);
  CHECK(s->input == find_elem(m, "src"));
  CHECK(s->outputs.n == 2);
  CHECK(s->f1 == 0.1);
  CHECK(s->f2 == 10);
  CHECK(s->npoints == 21);
  CHECK(s->lin == 0);
  CHECK(s->has_range == 1);
  s = &m->sections.v[1];
  CHECK(s->kind == SEC_TRA);
  CHECK(s->tf == 5);
  CHECK(s->npoints == 20);
  CHECK(s->impulse == 1);
  el_free(&x);
}

static void test_ic_of_integrator_output(void) {
  efix x;
  mp_model *m = el(&x,
                   "*SYSTEM;\nmass > C Ay = 1;\nBI > @Int Ay, yA;\nBI1 zA = Ay;\n"
                   "*TR;\nTR 0 1;\nIC yA = 1, zA = 2, V.mass = 3;\n");
  CHECK(m != NULL);
  CHECK(m && m->sections.n == 1 && m->sections.v[0].ic.n == 3);
  if (m && m->sections.n == 1 && m->sections.v[0].ic.n == 3) {
    const m_ic *ic = m->sections.v[0].ic.v;
    CHECK(ic[0].kind == IC_VAR);
    CHECK(ic[0].index == m->signals.v[find_signal(m, "yA")].var);
    CHECK(ic[0].value == 1);
    CHECK(ic[1].kind == IC_VAR);
    CHECK(ic[1].index == m->signals.v[find_signal(m, "zA")].var);
    CHECK(ic[2].kind == IC_CAP_V);
    CHECK(ic[2].index == find_elem(m, "mass"));
    CHECK(ic[2].value == 3);
  }
  el_free(&x);
}

static void test_ic_of_inductor_current(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nL1 > L A = 1;\n*TR;\nTR 0 1;\nIC I.L1 = 0.5;\n");
  CHECK(m != NULL);
  CHECK(m && m->sections.n == 1 && m->sections.v[0].ic.n == 1);
  if (m && m->sections.n == 1 && m->sections.v[0].ic.n == 1) {
    CHECK(m->sections.v[0].ic.v[0].kind == IC_IND_I);
    CHECK(m->sections.v[0].ic.v[0].index == find_elem(m, "L1"));
    CHECK(m->sections.v[0].ic.v[0].value == 0.5);
  }
  el_free(&x);
}

/* ---- errors ------------------------------------------------------------------------------------------ */

static void test_err_undefined_with_suggestion(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass = 1;\nF > J A = masss;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "undefined name 'masss'"));
  CHECK(has_err_at(&x.d, 3, "did you mean 'mass'"));
  el_free(&x);
}

static void test_err_duplicate_case(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nm = 1;\nM = 2;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "case-insensitive"));
  CHECK(has_err_at(&x.d, 3, "line 2"));
  el_free(&x);
  /* a parameter m and a node M */
  m = el(&x, "*SYSTEM;\nm = 1;\nC1 > C M = m;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "case-insensitive"));
  el_free(&x);
}

static void test_err_node_and_element(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nk = 100;\nmass > C Ay = 1;\nspring > L mass = 1/k;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 4, "mass"));
  CHECK(has_err_at(&x.d, 4, "element"));
  el_free(&x);
}

static void test_err_definition_cycle(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nz = 1;\na = b + 1;\nb = a*2;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err(&x.d, "a -> b -> a"));
  CHECK(has_err_at(&x.d, 3, "cycle"));
  el_free(&x);
  /* three members */
  m = el(&x, "*SYSTEM;\na = c;\nb = a;\nc = b + time;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err(&x.d, "a -> c -> b -> a"));
  el_free(&x);
}

static void test_err_submodel_recursion(void) {
  efix x;
  mp_model *m = el(&x,
                   "Ping in, out;\n  p > @Pong in, out;\nEO@;\n"
                   "Pong in, out;\n  q > @Ping in, out;\nEO@;\n"
                   "*SYSTEM;\nBS u = sin(time);\nx > @Ping u, w;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors >= 1);
  CHECK(has_err(&x.d, "recursive"));
  CHECK(has_err(&x.d, "Ping -> Pong -> Ping") || has_err(&x.d, "Pong -> Ping -> Pong"));
  el_free(&x);
  /* a submodel calling itself */
  m = el(&x, "Self a;\n s > @Self a;\nEO@;\n*SYSTEM;\nE1 > E A = 1;\nx > @Self A;\n");
  CHECK(m == NULL);
  CHECK(has_err(&x.d, "recursive"));
  el_free(&x);
}

static void test_err_sysvar_count(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nSYSVAR x, y;\nx = 1;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "SYSVAR"));
  CHECK(has_err_at(&x.d, 2, "2 SYSVAR"));
  CHECK(has_err_at(&x.d, 2, "1 equation"));
  el_free(&x);
}

static void test_err_table_decreasing(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nz = 1;\nf /TAB/ 0,0, 2,1,\n   1,2;\ny = f(time);\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err(&x.d, "decrease"));
  CHECK(has_err_at(&x.d, 4, NULL) || has_err_at(&x.d, 3, NULL));
  el_free(&x);
  /* a repeated abscissa is a jump, not an error */
  m = el(&x, "*SYSTEM;\nf /TAB/ 0,0, 1,0, 1,1, 2,1;\ny = f(time);\n");
  CHECK(m != NULL);
  el_free(&x);
}

static void test_err_lin_unknown_key(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nz = 1;\ng /LIN/ A=1, Q=2;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "'Q'"));
  CHECK(has_err_at(&x.d, 3, "key"));
  el_free(&x);
}

static void test_err_extra_actual(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E a = 1;\nI1 > @Int a, b, c;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "extra actual"));
  el_free(&x);
}

static void test_err_missing_actual(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E a = 1;\nI1 > @Int a;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "missing actual"));
  CHECK(has_err_at(&x.d, 3, "'out'"));
  el_free(&x);
}

static void test_err_missing_parameter(void) {
  efix x;
  mp_model *m = el(&x, "Gain2 in, out / k;\nBS out = k*in;\nEO@;\n*SYSTEM;\nE1 > E a = 1;\nG1 > @Gain2 a, y;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 6, "'k'"));
  CHECK(has_err_at(&x.d, 6, "default"));
  el_free(&x);
}

static void test_err_unknown_parameter(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E a = 1;\nI1 > @Int a, y / gain = 2;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "'gain'"));
  el_free(&x);
  /* an extra positional parameter */
  m = el(&x, "*SYSTEM;\nE1 > E a = 1;\nI1 > @Int a, y / 1, 2;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "parameter"));
  el_free(&x);
}

static void test_err_unknown_submodel(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E a = 1;\nI1 > @Foo a, y;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "Foo"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nE1 > E a = 1;\nI1 > @Itn a, y;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "did you mean '@Int'"));
  el_free(&x);
}

static void test_err_through_of_block(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nk = 100;\nmass > C Ay = 1;\nBI1 yA = Ay;\nspring > J Ay = k*I.BI1;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 5, "use its output"));
  CHECK(has_err_at(&x.d, 5, "yA"));
  el_free(&x);
  /* the bare name of a block too */
  m = el(&x, "*SYSTEM;\nmass > C Ay = 1;\nBI1 yA = Ay;\nF > J Ay = BI1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 4, "use its output"));
  el_free(&x);
}

static void test_err_through_of_node_and_instance(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C Ay = 1;\nF > J Ay = I.Ay;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "node"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nmass > C Ay = 1;\nI1 > @Int Ay, y;\nF > J Ay = I1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 4, "instance"));
  el_free(&x);
}

static void test_err_reserved_and_builtin(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nz = 1;\ntime = 1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "reserved"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nz = 1;\nsin = 2;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "built-in"));
  el_free(&x);
}

static void test_err_ic_of_source(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nball > C Ay = 0.5;\nFg > J Ay = 4.9;\n*TR; TR 0 1;\nIC I.Fg = 1;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 5, "state"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nball > C Ay = 0.5;\nFg > J Ay = 4.9;\n*TR; TR 0 1;\nIC V.Fg = 1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 5, "state"));
  el_free(&x);
}

static void test_err_input_not_source(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nsrc > E A = 1;\nR1 > R A = 1;\n*AC;\nINPUT R1;\nOUTPUT A;\nAC 1 10;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 5, "source"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nsrc > E A = 1;\nk = 2;\n*PZ;\nINPUT k;\nOUTPUT A;\nPZ;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 5, "source"));
  el_free(&x);
}

static void test_err_tr_final_time(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C A = 1;\n*TR;\nTR 1 1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 4, "final time"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nmass > C A = 1;\n*TR;\nTR 0 time;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 4, "constant"));
  el_free(&x);
}

static void test_err_unknown_option(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C A = 1;\n*TR;\nTR 0 1;\nOPT method = 2;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 5, "method"));
  el_free(&x);
}

static void test_err_sweep_of_variable(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C A = 1;\nv = A*2;\n*TR;\nTR 0 1;\nSWEEP v = 1, 2;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 6, "parameter"));
  el_free(&x);
}

static void test_err_pair2_of_two_pole(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C A = 1;\nv = V2.mass;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "pole pair"));
  el_free(&x);
}

static void test_errors_report_all_lines(void) {
  /* independent errors in one file are all reported, each with its line */
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\na = nope1;\nb = 1;\nc = nope2;\nd = nope3 + b;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 3);
  CHECK(has_err_at(&x.d, 2, "nope1"));
  CHECK(has_err_at(&x.d, 4, "nope2"));
  CHECK(has_err_at(&x.d, 5, "nope3"));
  el_free(&x);
}


/* ---- more language rules ------------------------------------------------------------------------ */

static void test_vd_of_definition(void) {
  /* language.md 5.2: VD.d of a definition d is %d */
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nd = 2*A;\ne = VD.d;\nf = %d;\n");
  CHECK(m != NULL);
  CHECK_STR(def_text(m, "e"), "2*VD.A");
  CHECK_STR(def_text(m, "f"), "2*VD.A");
  el_free(&x);
}

static void test_sysvar_declared_after_use(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nx = y^2;\nSYSVAR x, y;\n0 = VD.y + y;\n");
  CHECK(m != NULL);
  CHECK(m && m->eqs.n == 2);
  CHECK(m && m->defs.n == 0);
  el_free(&x);
}

static void test_random_and_delay_are_variables(void) {
  /* language.md 3.1: a definition that calls rnd, gauss or delay is a variable */
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nr = rnd(0.1, 7);\ng = gauss(0.1, 2);\ndl = delay(1, 0.5);\n");
  CHECK(m != NULL);
  CHECK(find_def(m, "r") >= 0);
  CHECK(find_def(m, "g") >= 0);
  CHECK(find_def(m, "dl") >= 0);
  CHECK(find_param(m, "r") < 0);
  CHECK(m && m->params.n == 0);
  el_free(&x);
}

static void test_keywords_as_system_names(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\ntr = 1m;\nlin = 2;\nstep = 3;\nfile = 4;\nprint = 5;\nac = tr*lin;\n");
  CHECK(m != NULL);
  CHECK(param_value(m, "tr") == 1e-3);
  CHECK(param_value(m, "step") == 3);
  CHECK(param_value(m, "file") == 4);
  CHECK(param_value(m, "print") == 5);
  CHECK(param_value(m, "ac") == 2e-3);
  el_free(&x);
}

static void test_default_uses_earlier_parameter(void) {
  efix x;
  mp_model *m = el(&x,
                   "Sub a / k = 2, mm = k*3;\nG a = mm;\nEO@;\n"
                   "*SYSTEM;\nE1 > E A = 1;\ns1 > @Sub A;\ns2 > @Sub A / 5;\ns3 > @Sub A / mm = 1;\n");
  CHECK(m != NULL);
  CHECK(param_value(m, "s1.k") == 2);
  CHECK(param_value(m, "s1.mm") == 6);
  CHECK(param_value(m, "s2.k") == 5);
  CHECK(param_value(m, "s2.mm") == 15);
  CHECK(param_value(m, "s3.mm") == 1);
  int e = find_elem(m, "s2.G");
  CHECK(e >= 0 && m->elems.v[e].value && m->elems.v[e].value->num == 15);
  el_free(&x);
}

static void test_body_does_not_see_caller(void) {
  efix x;
  mp_model *m = el(&x, "Sub2 a;\nG a = kk;\nEO@;\n*SYSTEM;\nkk = 1;\nE1 > E A = 1;\ns3 > @Sub2 A;\n");
  CHECK(m == NULL);
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "undefined name 'kk'"));
  el_free(&x);
}

static void test_four_pole_single_node_pairs(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nT1 > T A, B = 2;\nG9 > G B = 1;\nv2 = V2.T1;\ni2 = I2.T1;\n");
  CHECK(m != NULL);
  int e = find_elem(m, "T1");
  CHECK(e >= 0 && m->elems.v[e].n[0] == find_node(m, "A"));
  CHECK(e >= 0 && m->elems.v[e].n[1] == 0);
  CHECK(e >= 0 && m->elems.v[e].n[2] == find_node(m, "B"));
  CHECK(e >= 0 && m->elems.v[e].n[3] == 0);
  CHECK(e >= 0 && m->elems.v[e].i2 >= 0);
  CHECK_STR(def_text(m, "v2"), "B");
  CHECK_STR(def_text(m, "i2"), "I2.T1");
  el_free(&x);
}

static void test_mutual_inductance(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nL1 > L A = 1;\nL2 > L B = 2;\nR1 > R B = 1;\nMx > M L1, L2 = 0.5;\n");
  CHECK(m != NULL);
  int e = find_elem(m, "Mx");
  CHECK(e >= 0 && m->elems.v[e].type == EL_M);
  CHECK(e >= 0 && m->elems.v[e].l1 == find_elem(m, "L1"));
  CHECK(e >= 0 && m->elems.v[e].l2 == find_elem(m, "L2"));
  CHECK(e >= 0 && m->elems.v[e].i == -1);
  el_free(&x);
  m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nL1 > L A = 1;\nC2 > C B = 2;\nMx > M L1, C2 = 0.5;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 5, "not an L element"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nL1 > L A = 1;\nL2 > L A = 2;\nMx > M L1, L2 = 0.5;\nv = I.Mx;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 6, "mutual"));
  el_free(&x);
}

static void test_bt_coefficients(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nk = 2;\nE1 > E u = 1;\nBT1 y = u / (1, k) / (3, 4, 5);\n");
  CHECK(m != NULL);
  int e = find_elem(m, "BT1");
  CHECK(e >= 0 && m->elems.v[e].type == EL_BT);
  CHECK(e >= 0 && m->elems.v[e].nnum == 2);
  CHECK(e >= 0 && m->elems.v[e].nden == 3);
  CHECK(e >= 0 && m->elems.v[e].num && m->elems.v[e].num[1] == 2);
  CHECK(e >= 0 && m->elems.v[e].den && m->elems.v[e].den[2] == 5);
  CHECK(e >= 0 && m->elems.v[e].out == find_signal(m, "y"));
  el_free(&x);
  /* numerator degree above the denominator's, and a zero highest denominator coefficient */
  m = el(&x, "*SYSTEM;\nE1 > E u = 1;\nBT1 y = u / (1, 2, 3) / (1, 1);\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "degree"));
  el_free(&x);
  m = el(&x, "*SYSTEM;\nE1 > E u = 1;\nBT1 y = u / (1) / (1, 0);\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "highest denominator"));
  el_free(&x);
}

static void test_lin_defaults(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nf1 /LIN/ B=2;\nf2 /lin/ a=1, su=0;\nE1 > E A = f1(time) + f2(time);\n");
  CHECK(m != NULL);
  CHECK(m && m->nufns == 2);
  if (m && m->nufns == 2) {
    const xufn *a = xpool_ufn(m->pool, 0);
    CHECK(a->a == 0);
    CHECK(a->b == 2);
    CHECK(isinf(a->l) && a->l < 0);
    CHECK(isinf(a->u) && a->u > 0);
    CHECK(a->sl == 2);
    CHECK(a->su == 2);
    const xufn *b = xpool_ufn(m->pool, 1);
    CHECK(b->a == 1);
    CHECK(b->b == 1);
    CHECK(b->sl == 1);
    CHECK(b->su == 0);
  }
  el_free(&x);
}

static void test_err_table_abscissa_not_constant(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nz = 1;\nf /TAB/ 0,0, time,1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "constant"));
  el_free(&x);
}

static void test_err_name_only_in_expression(void) {
  /* a name used only in an expression is not a node */
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nmass > C A = 1;\nF > J A = Bx;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "undefined name 'Bx'"));
  el_free(&x);
}

static void test_err_signal_as_pole(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nBI1 y = A;\nG1 > G y = 1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 4, "signal"));
  el_free(&x);
}

static void test_err_signal_produced_twice(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nE1 > E A = 1;\nBI1 y = A;\nBS2 y = 2*A;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 4, "'y'"));
  el_free(&x);
}

static void test_ic_of_sysvar(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\nSYSVAR y, w;\n0 = VD.y + y;\nw = 2*y;\n*TR;\nTR 0 1;\nIC y = 1;\n");
  CHECK(m != NULL);
  CHECK(m && m->sections.n == 1 && m->sections.v[0].ic.n == 1);
  if (m && m->sections.n == 1 && m->sections.v[0].ic.n == 1) {
    CHECK(m->sections.v[0].ic.v[0].kind == IC_VAR);
    CHECK(m->sections.v[0].ic.v[0].index == m->sysvars.v[0].var);
  }
  el_free(&x);
  /* a SYSVAR whose derivative no equation reads is not a state */
  m = el(&x, "*SYSTEM;\nSYSVAR y, w;\n0 = VD.y + y;\nw = 2*y;\n*TR;\nTR 0 1;\nIC w = 1;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 7, "state"));
  el_free(&x);
}


static void test_dc_sweep_default_and_sweep_count(void) {
  efix x;
  mp_model *m = el(&x, "*SYSTEM;\np = 1;\nmass > C A = p;\n*TR;\nDC p = 0, 2;\n");
  CHECK(m != NULL);
  CHECK(m && m->sections.n == 1 && m->sections.v[0].dc_n == 50);
  CHECK(m && m->sections.n == 1 && m->sections.v[0].dc_to == 2);
  el_free(&x);
  m = el(&x, "*SYSTEM;\np = 1;\nmass > C A = p;\n*TR;\nTR 0 1;\nSWEEP p = 0, 1, 1 LIN;\n");
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 6, "SWEEP"));
  el_free(&x);
}

/* ---- files: libraries and table files ------------------------------------------------------------ */

static char tmpdir[256];

static int write_file(const char *dir, const char *name, const char *text) {
  char path[512];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  FILE *f = fopen(path, "w");
  if (!f) return 0;
  fputs(text, f);
  fclose(f);
  return 1;
}

static void remove_tree(const char *dir) {
  DIR *dp = opendir(dir);
  if (!dp) return;
  struct dirent *de;
  while ((de = readdir(dp))) {
    if (strcmp(de->d_name, ".") == 0 || strcmp(de->d_name, "..") == 0) continue;
    char path[600];
    snprintf(path, sizeof path, "%s/%s", dir, de->d_name);
    if (remove(path) != 0) remove_tree(path);
  }
  closedir(dp);
  remove(dir);
}

/* Parses and elaborates text as the file DIR/name. */
static mp_model *el_file(efix *x, const char *dir, const char *name, const char *text, const elab_opts *o) {
  diag_init(&x->d);
  arena_init(&x->a);
  char path[512];
  snprintf(path, sizeof path, "%s/%s", dir, name);
  mp_source *src = diag_add_source(&x->d, path, text, strlen(text));
  x->f = parse_source(src, 0, &x->a, &x->d);
  x->m = x->d.nerrors ? NULL : elab_model(x->f, o, &x->d);
  return x->m;
}

static int make_dirs(void) {
  snprintf(tmpdir, sizeof tmpdir, "%s/mpsim_elab_XXXXXX", getenv("TMPDIR") ? getenv("TMPDIR") : "/tmp");
  if (!mkdtemp(tmpdir)) return 0;
  char sub[300];
  snprintf(sub, sizeof sub, "%s/prob", tmpdir);
  if (mkdir(sub, 0700) != 0) return 0;
  snprintf(sub, sizeof sub, "%s/lib1", tmpdir);
  if (mkdir(sub, 0700) != 0) return 0;
  snprintf(sub, sizeof sub, "%s/lib2", tmpdir);
  if (mkdir(sub, 0700) != 0) return 0;
  return 1;
}

static void test_library_lookup(void) {
  if (!make_dirs()) {
    CHECK(!"cannot make a temporary folder");
    return;
  }
  char prob[300], lib1[300], lib2[300];
  snprintf(prob, sizeof prob, "%s/prob", tmpdir);
  snprintf(lib1, sizeof lib1, "%s/lib1", tmpdir);
  snprintf(lib2, sizeof lib2, "%s/lib2", tmpdir);
  /* lib1/mylib.dyn: the file name compared without regard to case; a helper submodel */
  CHECK(write_file(lib1, "mylib.dyn", "MyLib a / k = 3;\nG a = k;\nh > @Helper a;\nEO@;\nHelper b;\nR b = 7;\nEO@;\n"));
  /* the same name in the problem's folder and in lib1: the problem's folder wins */
  CHECK(write_file(prob, "Dup.dyn", "Dup a;\nG a = 1;\nEO@;\n"));
  CHECK(write_file(lib1, "Dup.dyn", "Dup a;\nG a = 2;\nEO@;\n"));
  /* an Int in a -L folder comes before the standard library */
  CHECK(write_file(lib2, "Int.dyn", "Int in, out / c = 1;\nBS out = 5*in;\nEO@;\n"));
  /* a library file with *SYSTEM, and one that does not define its name */
  CHECK(write_file(lib1, "Bad.dyn", "Bad a;\nG a = 1;\nEO@;\n*SYSTEM;\n"));
  CHECK(write_file(lib1, "Other.dyn", "NotOther a;\nG a = 1;\nEO@;\n"));

  const char *dirs1[] = {lib1};
  elab_opts o;
  memset(&o, 0, sizeof o);
  o.nlibdirs = 1;
  o.libdirs = dirs1;
  efix x;
  mp_model *m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nE1 > E A = 1;\nx > @MYLIB A;\nd > @Dup A;\n", &o);
  CHECK(m != NULL);
  int e = find_elem(m, "x.G");
  CHECK(e >= 0 && m->elems.v[e].value && m->elems.v[e].value->num == 3);
  e = find_elem(m, "x.h.R");
  CHECK(e >= 0 && m->elems.v[e].type == EL_R);
  e = find_elem(m, "d.G");
  CHECK(e >= 0 && m->elems.v[e].value && m->elems.v[e].value->num == 1);
  el_free(&x);

  /* MPSIM_PATH folders, after -L; -L lib2 shadows the standard Int */
  memset(&o, 0, sizeof o);
  const char *dirs2[] = {lib2};
  o.nlibdirs = 1;
  o.libdirs = dirs2;
  char mp[700];
  snprintf(mp, sizeof mp, "/nonexistent_mpsim_dir:%s", lib1);
  o.mpsim_path = mp;
  m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nE1 > E A = 1;\nx > @mylib A;\ni > @Int A, y;\n", &o);
  CHECK(m != NULL);
  CHECK(find_elem(m, "x.G") >= 0);
  CHECK(find_elem(m, "i.BS") >= 0);
  CHECK(find_elem(m, "i.BI") < 0);
  el_free(&x);

  memset(&o, 0, sizeof o);
  o.nlibdirs = 1;
  o.libdirs = dirs1;
  m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nE1 > E A = 1;\nb > @Bad A;\n", &o);
  CHECK(m == NULL);
  CHECK(has_err(&x.d, "library"));
  el_free(&x);
  m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nE1 > E A = 1;\nb > @Other A;\n", &o);
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "Other"));
  el_free(&x);
  /* without -L the library is not found */
  memset(&o, 0, sizeof o);
  m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nE1 > E A = 1;\nx > @MyLib A;\n", &o);
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 3, "MyLib"));
  el_free(&x);
}

static void test_table_file(void) {
  char prob[300];
  snprintf(prob, sizeof prob, "%s/prob", tmpdir);
  CHECK(write_file(prob, "tab.csv", "time,value\n# a comment\n0, 0\n1;2\n\n2 4\n3\t6\n"));
  CHECK(write_file(prob, "bad.csv", "0,0\n1,x\n"));
  CHECK(write_file(prob, "down.csv", "0,0\n2,1\n1,2\n"));
  elab_opts o;
  memset(&o, 0, sizeof o);
  efix x;
  mp_model *m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nf /tab/ FILE \"tab.csv\";\nE1 > E A = f(time);\n", &o);
  CHECK(m != NULL);
  CHECK(m && m->nufns == 1);
  if (m && m->nufns == 1) {
    const xufn *t = xpool_ufn(m->pool, 0);
    CHECK(t->kind == UFN_TAB);
    CHECK(t->n == 4);
    CHECK(t->n == 4 && t->x[1] == 1 && t->y[1] == 2);
    CHECK(t->n == 4 && t->x[3] == 3 && t->y[3] == 6);
  }
  el_free(&x);
  m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nf /tab/ FILE \"bad.csv\";\nE1 > E A = f(time);\n", &o);
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 2, "two numbers"));
  el_free(&x);
  m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nf /tab/ FILE \"down.csv\";\nE1 > E A = f(time);\n", &o);
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 2, "decrease"));
  el_free(&x);
  m = el_file(&x, prob, "t.dyn", "*SYSTEM;\nf /tab/ FILE \"none.csv\";\nE1 > E A = f(time);\n", &o);
  CHECK(m == NULL);
  CHECK(has_err_at(&x.d, 2, "none.csv"));
  el_free(&x);
  remove_tree(tmpdir);
}

/* ---- the course cases ---------------------------------------------------------------------------- */

static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static void test_course_cases(void) {
  const char *dir = "tests/cases";
  DIR *dp = opendir(dir);
  if (!dp) {
    dir = "../shared/cases";
    dp = opendir(dir);
  }
  CHECK(dp != NULL);
  if (!dp) {
    fprintf(stderr, "test_elab: run from the repository root (no tests/cases here)\n");
    return;
  }
  VEC(char *) files = {0};
  struct dirent *de;
  while ((de = readdir(dp))) {
    size_t n = strlen(de->d_name);
    if (n > 4 && strcmp(de->d_name + n - 4, ".dyn") == 0) {
      strbuf b = {0};
      sb_printf(&b, "%s/%s", dir, de->d_name);
      vec_push(files, sb_take(&b));
    }
  }
  closedir(dp);
  qsort(files.v, (size_t)files.n, sizeof(char *), cmp_str);
  CHECK(files.n >= 20);
  for (int i = 0; i < files.n; i++) {
    mp_diags d;
    diag_init(&d);
    arena a;
    arena_init(&a);
    mp_source *src = diag_read_source(&d, files.v[i]);
    CHECK(src != NULL);
    if (src) {
      ast_file *f = parse_source(src, 0, &a, &d);
      elab_opts o;
      memset(&o, 0, sizeof o);
      mp_model *m = d.nerrors ? NULL : elab_model(f, &o, &d);
      CHECK(d.nerrors == 0);
      CHECK(m != NULL);
      CHECK(m && m->sections.n >= 1);
      if (d.nerrors) {
        fprintf(stderr, "%s:\n", files.v[i]);
        diag_print(&d, stderr);
      }
      model_free(m);
    }
    arena_free(&a);
    diag_free(&d);
    free(files.v[i]);
  }
  vec_free(files);
}

int main(void) {
  test_parameters_fold();
  test_order_independence();
  test_param_doc();
  test_define_override();
  test_define_case_insensitive();
  test_define_unknown_name();
  test_define_of_variable();
  test_define_reaches_call_parameter();
  test_variables_versus_parameters();
  test_bare_element_name();
  test_element_across_variable();
  test_digit_node();
  test_case_insensitive_names();
  test_sysvar_equations();
  test_implicit_equation_forms();
  test_user_functions();
  test_nested_names();
  test_nested_default_parameters();
  test_instance_name_from_system_definition();
  test_standard_library();
  test_local_definition_shadows_stdlib();
  test_call_signal_and_inner_block();
  test_call_positional_parameter();
  test_call_expression_actual();
  test_terminal_kinds();
  test_print_items_text_and_unit();
  test_call_output_signal_unit();
  test_tr_section_values();
  test_ac_section_values();
  test_ic_of_integrator_output();
  test_ic_of_inductor_current();
  test_err_undefined_with_suggestion();
  test_err_duplicate_case();
  test_err_node_and_element();
  test_err_definition_cycle();
  test_err_submodel_recursion();
  test_err_sysvar_count();
  test_err_table_decreasing();
  test_err_lin_unknown_key();
  test_err_extra_actual();
  test_err_missing_actual();
  test_err_missing_parameter();
  test_err_unknown_parameter();
  test_err_unknown_submodel();
  test_err_through_of_block();
  test_err_through_of_node_and_instance();
  test_err_reserved_and_builtin();
  test_err_ic_of_source();
  test_err_input_not_source();
  test_err_tr_final_time();
  test_err_unknown_option();
  test_err_sweep_of_variable();
  test_err_pair2_of_two_pole();
  test_errors_report_all_lines();
  test_vd_of_definition();
  test_sysvar_declared_after_use();
  test_random_and_delay_are_variables();
  test_keywords_as_system_names();
  test_default_uses_earlier_parameter();
  test_body_does_not_see_caller();
  test_four_pole_single_node_pairs();
  test_mutual_inductance();
  test_bt_coefficients();
  test_lin_defaults();
  test_err_table_abscissa_not_constant();
  test_err_name_only_in_expression();
  test_err_signal_as_pole();
  test_err_signal_produced_twice();
  test_ic_of_sysvar();
  test_dc_sweep_default_and_sweep_count();
  test_library_lookup();
  test_table_file();
  test_course_cases();
  return test_summary("test_elab");
}
