/* test_parse.c — unit tests of the parser (src/parse.c, language.md sections 2-5 and the analysis
 * statements): every system statement form, submodel definitions, analysis statements in their
 * sections, expression precedence (checked on the shape of the tree), expression texts,
 * documentation comments, error messages with their lines, and error recovery.
 */
#include <stdlib.h>
#include <string.h>

#include "ast.h"
#include "test.h"

/* ---- helpers -------------------------------------------------------------------------------- */

typedef struct pfix {
  mp_diags d;
  arena a;
  ast_file *f;
} pfix;

static ast_file *ps(pfix *x, const char *text) {
  diag_init(&x->d);
  arena_init(&x->a);
  mp_source *src = diag_add_source(&x->d, "t.dyn", text, strlen(text));
  x->f = parse_source(src, 0, &x->a, &x->d);
  return x->f;
}

static void ps_free(pfix *x) {
  arena_free(&x->a);
  diag_free(&x->d);
}

/* System statement i, NULL when there are fewer. */
static const ast_stmt *sys(const pfix *x, int i) { return i < x->f->system.n ? x->f->system.v[i] : NULL; }

/* Analysis statement i of section k. */
static const ast_astmt *ana(const pfix *x, int k, int i) {
  if (k >= x->f->sections.n) return NULL;
  const ast_section *s = x->f->sections.v[k];
  return i < s->stmts.n ? s->stmts.v[i] : NULL;
}

static int has_msg(const mp_diags *d, const char *sub) {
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

/* Every definition, element (but N) and equation kept in the tree has its value: a statement
 * that reported an error is not kept half-built (ast.h: "the tree holds every statement that
 * parsed"). */
static int stmts_complete(const pfix *x) {
  for (int i = 0; i < x->f->system.n; i++) {
    const ast_stmt *s = x->f->system.v[i];
    if ((s->kind == ST_DEF || s->kind == ST_EQ) && !s->value) return 0;
    if (s->kind == ST_EQ && !s->lhs) return 0;
    if (s->kind == ST_ELEM && s->el_type != EL_N && !s->value) return 0;
  }
  return 1;
}

static int dline(const mp_diags *d, int i) { return i < d->list.n ? d->list.v[i].loc.line : -1; }

/* The shape of an expression as an S-expression: (op a b), (neg a), (call f a ...), names with
 * their selector (V.x), numbers with %g. */
static void sx_rec(const ast_expr *e, strbuf *b) {
  if (!e) {
    sb_puts(b, "NULL");
    return;
  }
  switch (e->kind) {
    case AE_NUM: sb_printf(b, "%g", e->num); break;
    case AE_NAME:
      if (e->sel) sb_printf(b, "%s.", sel_names[e->sel]);
      sb_puts(b, e->name);
      break;
    case AE_UNARY: {
      static const char *un[] = {"neg", "plus", "not", "ddt"};
      sb_printf(b, "(%s ", e->op >= OP_NEG && e->op <= OP_DDT ? un[e->op - OP_NEG] : "?");
      sx_rec(e->args[0], b);
      sb_putc(b, ')');
      break;
    }
    case AE_BINARY:
      sb_printf(b, "(%s ", e->op < OP_NEG ? ae_op_text[e->op] : "?");
      sx_rec(e->args[0], b);
      sb_putc(b, ' ');
      sx_rec(e->args[1], b);
      sb_putc(b, ')');
      break;
    case AE_CALL:
      sb_printf(b, "(call %s", e->name);
      for (int i = 0; i < e->nargs; i++) {
        sb_putc(b, ' ');
        sx_rec(e->args[i], b);
      }
      sb_putc(b, ')');
      break;
  }
}

static char sx_buf[8][512];
static int sx_next;
/* The shape of e in a rotating static buffer (valid for the next 7 calls). */
static const char *sx(const ast_expr *e) {
  strbuf b = {0};
  sx_rec(e, &b);
  char *out = sx_buf[sx_next++ % 8];
  snprintf(out, 512, "%s", sb_str(&b));
  sb_free(&b);
  return out;
}

/* The shape of the value of `x = EXPR;` in a system section, or "ERROR" after errors. */
static const char *shape_of(const char *expr) {
  char text[512];
  snprintf(text, sizeof text, "*SYSTEM;\nx = %s;\n", expr);
  pfix x;
  ps(&x, text);
  const char *r = "ERROR";
  if (x.d.nerrors == 0 && x.f->system.n == 1 && sys(&x, 0)->kind == ST_DEF) r = sx(sys(&x, 0)->value);
  ps_free(&x);
  return r;
}

/* Number of errors parsing `x = EXPR;`. */
static int expr_errors(const char *expr) {
  char text[512];
  snprintf(text, sizeof text, "*SYSTEM;\nx = %s;\n", expr);
  pfix x;
  ps(&x, text);
  int n = x.d.nerrors;
  ps_free(&x);
  return n;
}

/* ---- system statements ------------------------------------------------------------------------- */

static void test_definition(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nk = 15.8k;\ntr = 1m;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->has_system == 1);
  CHECK(x.f->system.n == 2);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_DEF);
  CHECK_STR(s->name.name, "k");
  CHECK(s->name.loc.line == 2);
  CHECK(s->name.loc.col == 1);
  CHECK(s->value && s->value->kind == AE_NUM);
  CHECK(s->value && s->value->num == 15800);
  /* tr is a keyword only in analysis sections */
  s = sys(&x, 1);
  CHECK(s && s->kind == ST_DEF);
  CHECK_STR(s->name.name, "tr");
  ps_free(&x);
}

static void test_explicit_element(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nMASS > C Ax = m;\nspring > L Ay-By = 1/kAB;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_ELEM);
  CHECK(s->el_type == EL_C);
  CHECK(s->explicit_type == 1);
  CHECK_STR(s->name.name, "MASS");
  CHECK(s->npoles == 1);
  CHECK_STR(s->poles[0].a.name, "Ax");
  CHECK(s->poles[0].b.name == NULL);
  CHECK_STR(sx(s->value), "m");
  s = sys(&x, 1);
  CHECK(s && s->el_type == EL_L);
  CHECK(s->npoles == 1);
  CHECK_STR(s->poles[0].a.name, "Ay");
  CHECK_STR(s->poles[0].b.name, "By");
  CHECK(s->poles[0].b.loc.line == 3);
  CHECK(s->poles[0].b.loc.col == 15);
  CHECK_STR(sx(s->value), "(/ 1 kAB)");
  ps_free(&x);
}

static void test_element_typed_by_name(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nS1 S-B = yB < r;\nBI2 W = P;\nC1 1 = 2;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->system.n == 3);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_ELEM);
  CHECK(s->el_type == EL_S);
  CHECK(s->explicit_type == 0);
  CHECK_STR(s->name.name, "S1");
  CHECK_STR(s->poles[0].a.name, "S");
  CHECK_STR(s->poles[0].b.name, "B");
  CHECK_STR(sx(s->value), "(< yB r)");
  s = sys(&x, 1);
  CHECK(s && s->el_type == EL_BI); /* longest code first: BI, not B */
  CHECK_STR(s->poles[0].a.name, "W");
  CHECK_STR(sx(s->value), "P");
  s = sys(&x, 2);
  CHECK(s && s->el_type == EL_C);
  CHECK_STR(s->poles[0].a.name, "1"); /* a digit-string node */
  ps_free(&x);
}

static void test_element_type_codes(void) {
  CHECK(el_type_from_name("BI1") == EL_BI);
  CHECK(el_type_from_name("bd") == EL_BD);
  CHECK(el_type_from_name("BSx") == EL_BS);
  CHECK(el_type_from_name("BT1") == EL_BT);
  CHECK(el_type_from_name("Rx") == EL_R);
  CHECK(el_type_from_name("mass") == EL_M);
  CHECK(el_type_from_name("B1") == -1); /* no plain B type */
  CHECK(el_type_from_name("xyz") == -1);
  CHECK(el_type_lookup("c") == EL_C);
  CHECK(el_type_lookup("Bt") == EL_BT);
  CHECK(el_type_lookup("Q") == -1);
  CHECK(el_type_lookup("CC") == -1);
}

static void test_element_named_like_other_type(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nR > J Bx = dryf(Bx);\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_ELEM);
  CHECK_STR(s->name.name, "R");
  CHECK(s->el_type == EL_J);
  CHECK_STR(sx(s->value), "(call dryf Bx)");
  ps_free(&x);
}

static void test_four_pole(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nT12 > T W2-0, W1-0 = n21;\nY1 > Y a, c-d = g;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->el_type == EL_T);
  CHECK(s->npoles == 2);
  CHECK_STR(s->poles[0].a.name, "W2");
  CHECK_STR(s->poles[0].b.name, "0");
  CHECK_STR(s->poles[1].a.name, "W1");
  CHECK_STR(s->poles[1].b.name, "0");
  CHECK_STR(sx(s->value), "n21");
  s = sys(&x, 1);
  CHECK(s && s->el_type == EL_Y);
  CHECK(s->npoles == 2);
  CHECK(s->poles[0].b.name == NULL);
  CHECK_STR(s->poles[1].b.name, "d");
  ps_free(&x);
}

static void test_nullor_without_value(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nN1 > N a-b, c-d;\nN2 e-0, f;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->el_type == EL_N);
  CHECK(s->npoles == 2);
  CHECK(s->value == NULL);
  s = sys(&x, 1);
  CHECK(s && s->el_type == EL_N);
  CHECK(s->value == NULL);
  ps_free(&x);
  ps(&x, "*SYSTEM;\nN1 > N a-b, c-d = 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "nullor"));
  ps_free(&x);
}

static void test_mutual_inductance(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nMx > M L1, L2 = m;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->el_type == EL_M);
  CHECK(s->npoles == 2);
  CHECK_STR(s->poles[0].a.name, "L1");
  CHECK_STR(s->poles[1].a.name, "L2");
  CHECK_STR(sx(s->value), "m");
  ps_free(&x);
}

static void test_bt_block(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nBT1 y = u / (1, 2) / (3, 4, 5);\nBT2 z = (u/2) / (k) / (1, 2*k);\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->el_type == EL_BT);
  CHECK_STR(s->poles[0].a.name, "y");
  CHECK_STR(sx(s->value), "u");
  CHECK(s->nnum == 2);
  CHECK(s->nden == 3);
  CHECK(s->num[1]->num == 2);
  CHECK(s->den[2]->num == 5);
  s = sys(&x, 1);
  CHECK_STR(sx(s->value), "(/ u 2)");
  CHECK(s->nnum == 1);
  CHECK(s->nden == 2);
  CHECK_STR(sx(s->den[1]), "(* 2 k)");
  ps_free(&x);
  ps(&x, "*SYSTEM;\nBT1 y = u;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "coefficient"));
  ps_free(&x);
}

static void test_call_positional(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nBI > @Int f,phi / 2pi;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_CALL);
  CHECK_STR(s->name.name, "BI");
  CHECK_STR(s->sub.name, "Int");
  CHECK(s->sub.loc.col == 6);
  CHECK(s->nactuals == 2);
  CHECK_STR(sx(s->actuals[0]), "f");
  CHECK_STR(sx(s->actuals[1]), "phi");
  CHECK(s->nparams == 1);
  CHECK(s->params[0].key == NULL);
  CHECK(s->params[0].value->num == 2 * 3.14159265358979323846);
  ps_free(&x);
}

static void test_call_named(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx > @Int a,b / c = 2;\ny > @Sub a / 1, 2, k = 3;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->nparams == 1);
  CHECK_STR(s->params[0].key, "c");
  CHECK(s->params[0].value->num == 2);
  s = sys(&x, 1);
  CHECK(s && s->nparams == 3);
  CHECK(s->params[0].key == NULL);
  CHECK(s->params[1].key == NULL);
  CHECK_STR(s->params[2].key, "k");
  ps_free(&x);
  /* positional after named is an error */
  ps(&x, "*SYSTEM;\nx > @Sub a / k = 3, 4;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "positional"));
  ps_free(&x);
}

static void test_call_actual_with_division(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nI1 > @Int (F/m), v;\nI2 > @Int abs(Ay), path;\nI3 > @Int F/m, v;\n");
  CHECK(x.f->system.n >= 2);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->nactuals == 2);
  CHECK_STR(sx(s->actuals[0]), "(/ F m)");
  CHECK(s->nparams == 0);
  s = sys(&x, 1);
  CHECK(s && s->nactuals == 2);
  CHECK_STR(sx(s->actuals[0]), "(call abs Ay)");
  ps_free(&x);
  /* without parentheses the first '/' starts the parameters */
  ps(&x, "*SYSTEM;\nI3 > @Int F/m;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *t = sys(&x, 0);
  CHECK(t && t->nactuals == 1);
  CHECK(t && t->nparams == 1);
  CHECK_STR(sx(t->params[0].value), "m");
  ps_free(&x);
}

static void test_call_without_actuals(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nsrc > @Source;\ng > @Gen / 2;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(sys(&x, 0) && sys(&x, 0)->nactuals == 0);
  CHECK(sys(&x, 1) && sys(&x, 1)->nactuals == 0);
  CHECK(sys(&x, 1) && sys(&x, 1)->nparams == 1);
  ps_free(&x);
}

static void test_tab_inline(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nv /tab/ 0,0, tf/2,vmax, tf,0;\nw /TAB/ 0, 1, 1, 2;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_UFUNC);
  CHECK(s->uf_kind == UF_TAB);
  CHECK_STR(s->name.name, "v");
  CHECK(s->ndata == 6);
  CHECK(s->file == NULL);
  CHECK_STR(sx(s->data[2].value), "(/ tf 2)");
  CHECK(s->data[0].key == NULL);
  s = sys(&x, 1);
  CHECK(s && s->uf_kind == UF_TAB);
  CHECK(s->ndata == 4);
  ps_free(&x);
}

static void test_tab_file(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nF /tab/ FILE \"x.csv\";\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_UFUNC);
  CHECK(s->uf_kind == UF_TAB);
  CHECK_STR(s->file, "x.csv");
  CHECK(s->file_loc.line == 2);
  CHECK(s->file_loc.col == 14);
  ps_free(&x);
}

static void test_lin_keys(void) {
  pfix x;
  ps(&x, "*SYSTEM;\ndryf /LIN/ B=k0, L=-R0/k0, U=R0/k0, SL=0, SU=0;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->uf_kind == UF_LIN);
  CHECK(s->ndata == 5);
  CHECK_STR(s->data[0].key, "B");
  CHECK_STR(s->data[1].key, "L");
  CHECK_STR(sx(s->data[1].value), "(/ (neg R0) k0)");
  CHECK_STR(s->data[4].key, "SU");
  ps_free(&x);
  ps(&x, "*SYSTEM;\nf /lin/ 1, 2;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "/LIN/"));
  ps_free(&x);
}

static void test_pol(void) {
  pfix x;
  ps(&x, "*SYSTEM;\np3 /POL/ 1, 2, 3;\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->uf_kind == UF_POL);
  CHECK(s->ndata == 3);
  CHECK(s->data[2].value->num == 3);
  ps_free(&x);
}

static void test_sysvar_and_equations(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nSYSVAR x, v;\n0 = VD.x + x - u;\nm*VD.v = F - b*v;\nx = y^2;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->system.n == 4);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->kind == ST_SYSVAR);
  CHECK(s->nnames == 2);
  CHECK_STR(s->names[0].name, "x");
  CHECK_STR(s->names[1].name, "v");
  s = sys(&x, 1);
  CHECK(s && s->kind == ST_EQ);
  CHECK_STR(sx(s->lhs), "0");
  CHECK_STR(sx(s->value), "(- (+ VD.x x) u)");
  s = sys(&x, 2);
  CHECK(s && s->kind == ST_EQ);
  CHECK_STR(sx(s->lhs), "(* m VD.v)");
  CHECK_STR(sx(s->value), "(- F (* b v))");
  /* `x = ...` parses as a definition; the elaborator makes it an equation (x is a SYSVAR) */
  s = sys(&x, 3);
  CHECK(s && (s->kind == ST_DEF || s->kind == ST_EQ));
  CHECK_STR(s->name.name, "x");
  ps_free(&x);
}

static void test_selector_lhs_is_equation(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nV.x = 3;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(sys(&x, 0) && sys(&x, 0)->kind == ST_EQ);
  CHECK_STR(sx(sys(&x, 0)->lhs), "V.x");
  ps_free(&x);
}

/* ---- submodel definitions ---------------------------------------------------------------------- */

static void test_submodel_int_header(void) {
  pfix x;
  ps(&x,
     ":: Integrator block\n"
     "Int in,   ::input\n"
     "    out / ::output\n"
     "    c = 1; ::coefficient\n"
     "BI out = c*in;\n"
     "EO@;\n"
     "*SYSTEM;\n"
     "x > @Int a, b;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->submodels.n == 1);
  const ast_submodel *m = x.f->submodels.n ? x.f->submodels.v[0] : NULL;
  CHECK(m != NULL);
  if (!m) {
    ps_free(&x);
    return;
  }
  CHECK_STR(m->name.name, "Int");
  CHECK(m->name.loc.line == 2);
  CHECK_STR(m->doc.text, "Integrator block");
  CHECK(m->nterms == 2);
  CHECK_STR(m->terms[0].name, "in");
  CHECK_STR(m->terms[1].name, "out");
  CHECK_STR(m->term_docs[0].text, "input");
  CHECK_STR(m->term_docs[1].text, "output");
  CHECK(m->nparams == 1);
  CHECK_STR(m->params[0].name.name, "c");
  CHECK(m->params[0].dflt && m->params[0].dflt->num == 1);
  CHECK_STR(m->params[0].doc.text, "coefficient");
  CHECK(m->body.n == 1);
  CHECK(m->body.v[0]->el_type == EL_BI);
  CHECK(m->end_loc.line == 6);
  CHECK(x.f->system.n == 1);
  ps_free(&x);
}

static void test_submodel_params(void) {
  pfix x;
  ps(&x,
     "Sub a, b / k, m = 2, n = m*k; ::[kg] a mass\n"
     "L a-b = 1/k;\n"
     "EO@;\n"
     "Two p;\n"
     "G p = 1;\n"
     "EO@;\n"
     "*SYSTEM;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->submodels.n == 2);
  const ast_submodel *m = x.f->submodels.v[0];
  CHECK(m->nterms == 2);
  CHECK(m->nparams == 3);
  CHECK(m->params[0].dflt == NULL);
  CHECK(m->params[1].dflt && m->params[1].dflt->num == 2);
  CHECK_STR(sx(m->params[2].dflt), "(* m k)");
  CHECK_STR(m->params[2].doc.unit, "kg");
  CHECK_STR(m->params[2].doc.text, "a mass");
  CHECK(m->params[0].doc.unit == NULL);
  const ast_submodel *t = x.f->submodels.v[1];
  CHECK_STR(t->name.name, "Two");
  CHECK(t->nterms == 1);
  CHECK(t->nparams == 0);
  CHECK(t->body.n == 1);
  ps_free(&x);
}

static void test_submodel_missing_eo(void) {
  pfix x;
  ps(&x, "Sub a;\nG a = 1;\n*SYSTEM;\nx = 1;\n");
  CHECK(x.d.nerrors >= 1);
  CHECK(has_err_at(&x.d, 1, "EO@"));
  ps_free(&x);
}

/* ---- analysis statements ------------------------------------------------------------------------- */

static const char *analysis_file =
    "*SYSTEM;\n"               /* 1 */
    "p = 1; tf = 2;\n"         /* 2 */
    "*TR;\n"                   /* 3 */
    "DC;\n"                    /* 4  s0 */
    "DC p = 0, 1, 10;\n"       /* 5  s1 */
    "TR 0 tf;\n"               /* 6  s2 */
    "TR -1, 5;\n"              /* 7  s3 */
    "IC a = 1, V.b = 2;\n"     /* 8  s4 */
    "PRINT(100) a, b;\n"       /* 9  s5 */
    "PRINT (a), b;\n"          /* 10 s6 */
    "PRINT(n);\n"              /* 11 s7 */
    "SWEEP p = 1, 2, 3;\n"     /* 12 s8 */
    "SWEEP p = 0, 1, 5 LIN;\n" /* 13 s9 */
    "FOURIER (T, 3) x;\n"      /* 14 s10 */
    "OPT rtol = 1e-8, maxord = 3;\n" /* 15 s11 */
    "*AC;\n"                   /* 16 */
    "INPUT src;\n"             /* 17 */
    "OUTPUT y, V.x;\n"         /* 18 */
    "AC 0.1 10 21;\n"          /* 19 */
    "AC LIN 1 10 10;\n"        /* 20 */
    "SWEEP p = 1, 2;\n"        /* 21 */
    "*PZ;\n"                   /* 22 */
    "INPUT src; OUTPUT y; PZ;\n" /* 23 */
    "*TRA;\n"                  /* 24 */
    "INPUT src; OUTPUT y; TRA 0 5 20; IMPULSE; STEP;\n" /* 25 */
    "*FRE;\n"                  /* 26 */
    "INPUT src; OUTPUT y; FRE 0.1 10;\n" /* 27 */
    "*END;\n";

static void test_sections(void) {
  pfix x;
  ps(&x, analysis_file);
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->sections.n == 5);
  static const int kinds[] = {SEC_TR, SEC_AC, SEC_PZ, SEC_TRA, SEC_FRE};
  static const int nstmts[] = {12, 5, 3, 5, 3};
  for (int i = 0; i < 5 && i < x.f->sections.n; i++) {
    CHECK(x.f->sections.v[i]->kind == kinds[i]);
    CHECK(x.f->sections.v[i]->index == i + 1);
    CHECK(x.f->sections.v[i]->stmts.n == nstmts[i]);
  }
  CHECK(x.f->sections.v[0]->loc.line == 3);
  CHECK(x.f->system.n == 2);
  ps_free(&x);
}

static void test_dc(void) {
  pfix x;
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 0, 0);
  CHECK(s && s->kind == AN_DC);
  CHECK(s && s->name.name == NULL);
  CHECK(s && s->nexprs == 0);
  s = ana(&x, 0, 1);
  CHECK(s && s->kind == AN_DC);
  CHECK_STR(s->name.name, "p");
  CHECK(s->nexprs == 3);
  CHECK(s->exprs[2]->num == 10);
  ps_free(&x);
}

static void test_tr(void) {
  pfix x;
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 0, 2);
  CHECK(s && s->kind == AN_TR);
  CHECK(s->nexprs == 2);
  CHECK_STR(sx(s->exprs[0]), "0");
  CHECK_STR(sx(s->exprs[1]), "tf");
  s = ana(&x, 0, 3);
  CHECK(s && s->kind == AN_TR);
  CHECK(s->nexprs == 2);
  CHECK_STR(sx(s->exprs[0]), "(neg 1)");
  CHECK_STR(sx(s->exprs[1]), "5");
  ps_free(&x);
}

static void test_tr_one_expression_is_error(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx = 1;\n*TR;\nTR 0 -1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 4, "TR takes 2 values"));
  ps_free(&x);
  ps(&x, "*SYSTEM;\nx = 1;\n*TR;\nTR 0 1 2;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 4, "TR takes 2 values"));
  ps_free(&x);
}

static void test_ic(void) {
  pfix x;
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 0, 4);
  CHECK(s && s->kind == AN_IC);
  CHECK(s->nitems == 2);
  CHECK(s->nexprs == 2);
  CHECK_STR(sx(s->items[0]), "a");
  CHECK_STR(sx(s->items[1]), "V.b");
  CHECK(s->exprs[0]->num == 1);
  CHECK(s->exprs[1]->num == 2);
  ps_free(&x);
}

static void test_print_forms(void) {
  pfix x;
  arena a;
  arena_init(&a);
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 0, 5);
  CHECK(s && s->kind == AN_PRINT);
  CHECK(s->count && s->count->num == 100);
  CHECK(s->nitems == 2);
  CHECK_STR(ast_expr_text(s->items[0], &a), "a");
  CHECK_STR(ast_expr_text(s->items[1], &a), "b");
  /* PRINT (a), b: a space before '(' — an item, not a count */
  s = ana(&x, 0, 6);
  CHECK(s && s->count == NULL);
  CHECK(s->nitems == 2);
  CHECK_STR(ast_expr_text(s->items[0], &a), "(a)");
  CHECK_STR(sx(s->items[0]), "a");
  /* PRINT(n); alone: an item */
  s = ana(&x, 0, 7);
  CHECK(s && s->count == NULL);
  CHECK(s->nitems == 1);
  CHECK_STR(ast_expr_text(s->items[0], &a), "(n)");
  ps_free(&x);
  ps(&x, "*SYSTEM;\nx = 1;\n*TR;\nTR 0 1;\nPRINT(a), b;\nPRINT(2*k) V.x, a+b*c;\n");
  CHECK(x.d.nerrors == 0);
  s = ana(&x, 0, 1);
  CHECK(s && s->count == NULL);
  CHECK(s && s->nitems == 2);
  s = ana(&x, 0, 2);
  CHECK(s && s->count != NULL);
  CHECK_STR(sx(s->count), "(* 2 k)");
  CHECK(s->nitems == 2);
  CHECK_STR(ast_expr_text(s->items[0], &a), "V.x");
  CHECK_STR(ast_expr_text(s->items[1], &a), "a+b*c");
  ps_free(&x);
  arena_free(&a);
}

static void test_sweep(void) {
  pfix x;
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 0, 8);
  CHECK(s && s->kind == AN_SWEEP);
  CHECK_STR(s->name.name, "p");
  CHECK(s->nexprs == 3);
  CHECK(s->lin == 0);
  s = ana(&x, 0, 9);
  CHECK(s && s->kind == AN_SWEEP);
  CHECK(s->nexprs == 3);
  CHECK(s->lin == 1);
  CHECK(s->exprs[2]->num == 5);
  s = ana(&x, 1, 4);
  CHECK(s && s->kind == AN_SWEEP);
  CHECK(s && s->nexprs == 2);
  ps_free(&x);
}

static void test_fourier(void) {
  pfix x;
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 0, 10);
  CHECK(s && s->kind == AN_FOURIER);
  CHECK(s->nexprs == 2);
  CHECK_STR(sx(s->exprs[0]), "T");
  CHECK(s->exprs[1]->num == 3);
  CHECK(s->nitems == 1);
  CHECK_STR(sx(s->items[0]), "x");
  ps_free(&x);
}

static void test_opt(void) {
  pfix x;
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 0, 11);
  CHECK(s && s->kind == AN_OPT);
  CHECK(s->nexprs == 2);
  CHECK_STR(s->keys[0].name, "rtol");
  CHECK(s->exprs[0]->num == 1e-8);
  CHECK_STR(s->keys[1].name, "maxord");
  CHECK(s->exprs[1]->num == 3);
  ps_free(&x);
}

static void test_ac_section(void) {
  pfix x;
  ps(&x, analysis_file);
  const ast_astmt *s = ana(&x, 1, 0);
  CHECK(s && s->kind == AN_INPUT);
  CHECK_STR(s->name.name, "src");
  s = ana(&x, 1, 1);
  CHECK(s && s->kind == AN_OUTPUT);
  CHECK(s->nitems == 2);
  CHECK_STR(sx(s->items[1]), "V.x");
  s = ana(&x, 1, 2);
  CHECK(s && s->kind == AN_AC);
  CHECK(s->lin == 0);
  CHECK(s->nexprs == 3);
  CHECK(s->exprs[0]->num == 0.1);
  CHECK(s->exprs[2]->num == 21);
  s = ana(&x, 1, 3);
  CHECK(s && s->kind == AN_AC);
  CHECK(s->lin == 1);
  CHECK(s->nexprs == 3);
  CHECK(s->exprs[0]->num == 1);
  ps_free(&x);
}

static void test_pz_tra_fre_sections(void) {
  pfix x;
  ps(&x, analysis_file);
  CHECK(ana(&x, 2, 2) && ana(&x, 2, 2)->kind == AN_PZ);
  const ast_astmt *s = ana(&x, 3, 2);
  CHECK(s && s->kind == AN_TRA);
  CHECK(s->nexprs == 3);
  CHECK(s->exprs[2]->num == 20);
  CHECK(ana(&x, 3, 3) && ana(&x, 3, 3)->kind == AN_IMPULSE);
  CHECK(ana(&x, 3, 4) && ana(&x, 3, 4)->kind == AN_STEP);
  s = ana(&x, 4, 2);
  CHECK(s && s->kind == AN_FRE);
  CHECK(s->nexprs == 2);
  CHECK(s->lin == 0);
  ps_free(&x);
}

static void test_statement_in_wrong_section(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx = 1;\n*PZ;\nINPUT s;\nPRINT x;\nPZ;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 5, "PRINT"));
  CHECK(x.f->sections.n == 1);
  CHECK(x.f->sections.v[0]->stmts.n == 2);
  ps_free(&x);
  ps(&x, "*SYSTEM;\nx = 1;\n*TR;\nTR 0 1;\nAC 1 10;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 5, "AC"));
  ps_free(&x);
  ps(&x, "*SYSTEM;\nx = 1;\n*TR;\nFOO 1;\nTR 0 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 4, "FOO"));
  ps_free(&x);
}

static void test_dc_sweep_value_count(void) {
  pfix x;
  ps(&x, "*SYSTEM;\np = 1;\n*TR;\nDC p = 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 4, "DC"));
  ps_free(&x);
  ps(&x, "*SYSTEM;\np = 1;\n*TR;\nSWEEP p = 1, 2 LIN;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 4, "SWEEP"));
  ps_free(&x);
}

static void test_ac_lin_needs_points(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx = 1;\n*AC;\nAC LIN 1 10;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 4, "LIN"));
  ps_free(&x);
}


static void test_number_list_space_paren(void) {
  /* analyses.md 2: in a number list a name followed by white space and '(' is not a call */
  pfix x;
  ps(&x, "*SYSTEM;\ntf = 1; f = 2;\n*TRA;\nINPUT s;\nTRA 0 tf (10);\n*TR;\nTR f(1) 2;\nTR a, -b;\n");
  CHECK(x.d.nerrors == 0);
  const ast_astmt *s = ana(&x, 0, 1);
  CHECK(s && s->kind == AN_TRA);
  CHECK(s && s->nexprs == 3);
  CHECK(s && s->nexprs == 3 && strcmp(sx(s->exprs[1]), "tf") == 0);
  CHECK(s && s->nexprs == 3 && strcmp(sx(s->exprs[2]), "10") == 0);
  s = ana(&x, 1, 0);
  CHECK(s && s->nexprs == 2);
  CHECK(s && s->nexprs == 2 && strcmp(sx(s->exprs[0]), "(call f 1)") == 0);
  s = ana(&x, 1, 1);
  CHECK(s && s->nexprs == 2);
  CHECK(s && s->nexprs == 2 && strcmp(sx(s->exprs[1]), "(neg b)") == 0);
  ps_free(&x);
}

static void test_end_section_ends_file(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx = 1;\n*END;\n*TR;\nthis is not = a statement $\n");
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->sections.n == 0);
  CHECK(x.f->system.n == 1);
  ps_free(&x);
}

static void test_title_one_trailing_star(void) {
  pfix x;
  ps(&x, "*: Title with stars **\n*SYSTEM;\nx = 1;\n");
  CHECK_STR(x.f->title, "Title with stars *");
  ps_free(&x);
}

static void test_ufunc_kind_any_case(void) {
  pfix x;
  ps(&x, "*SYSTEM;\na /Tab/ 0,1;\nb /Lin/ B=1;\nc /pol/ 1;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(sys(&x, 0) && sys(&x, 0)->uf_kind == UF_TAB);
  CHECK(sys(&x, 1) && sys(&x, 1)->uf_kind == UF_LIN);
  CHECK(sys(&x, 2) && sys(&x, 2)->uf_kind == UF_POL);
  ps_free(&x);
}

static void test_statements_share_a_line(void) {
  pfix x;
  ps(&x, "*SYSTEM; a = 1; b = 2;\nc =\n  3;\n*TR; TR 0 1; PRINT a;\n");
  CHECK(x.d.nerrors == 0);
  CHECK(x.f->system.n == 3);
  CHECK(sys(&x, 2) && sys(&x, 2)->value && sys(&x, 2)->value->num == 3);
  CHECK(x.f->sections.n == 1);
  CHECK(x.f->sections.n == 1 && x.f->sections.v[0]->stmts.n == 2);
  ps_free(&x);
}

/* ---- expressions ---------------------------------------------------------------------------------- */

static void test_precedence(void) {
  CHECK_STR(shape_of("a | b & c"), "(| a (& b c))");
  CHECK_STR(shape_of("a & b | c"), "(| (& a b) c)");
  CHECK_STR(shape_of("a + b*c"), "(+ a (* b c))");
  CHECK_STR(shape_of("a*b + c"), "(+ (* a b) c)");
  CHECK_STR(shape_of("a - b - c"), "(- (- a b) c)");
  CHECK_STR(shape_of("a / b / c"), "(/ (/ a b) c)");
  CHECK_STR(shape_of("-x^2"), "(neg (^ x 2))");
  CHECK_STR(shape_of("2^3^2"), "(^ 2 (^ 3 2))");
  CHECK_STR(shape_of("2^-1"), "(^ 2 (neg 1))");
  CHECK_STR(shape_of("!a & b"), "(& (not a) b)");
  CHECK_STR(shape_of("a < b + 1"), "(< a (+ b 1))");
  CHECK_STR(shape_of("a <= b & c > d"), "(& (<= a b) (> c d))");
  CHECK_STR(shape_of("a == b | c <> d"), "(| (== a b) (<> c d))");
  CHECK_STR(shape_of("a != b"), "(<> a b)");
  CHECK_STR(shape_of("a >= b"), "(>= a b)");
  CHECK_STR(shape_of("%x"), "(ddt x)");
  CHECK_STR(shape_of("%x*2"), "(* (ddt x) 2)");
  CHECK_STR(shape_of("+x - -y"), "(- (plus x) (neg y))");
  CHECK_STR(shape_of("(a + b)*c"), "(* (+ a b) c)");
  CHECK_STR(shape_of("a*-b"), "(* a (neg b))");
  CHECK_STR(shape_of("6*(time*(time<.5)+(1-time)*(time>.5))"),
            "(* 6 (+ (* time (< time 0.5)) (* (- 1 time) (> time 0.5))))");
}

static void test_calls_and_names(void) {
  CHECK_STR(shape_of("atan2(y, x)"), "(call atan2 y x)");
  CHECK_STR(shape_of("max(a, b, c)"), "(call max a b c)");
  CHECK_STR(shape_of("f()"), "(call f)");
  CHECK_STR(shape_of("sin(2*pi*time)"), "(call sin (* (* 2 pi) time))");
  CHECK_STR(shape_of("V.x - I.y + VD2.z"), "(+ (- V.x I.y) VD2.z)");
  CHECK_STR(shape_of("car.spring"), "car.spring");
  CHECK_STR(shape_of("v(time)"), "(call v time)");
}

static void test_comparison_not_associative(void) {
  CHECK(expr_errors("a<b<c") == 1);
  CHECK(expr_errors("a < b == c") == 1);
  CHECK(expr_errors("(a<b)<c") == 0);
  CHECK_STR(shape_of("(a<b)<c"), "(< (< a b) c)");
  pfix x;
  ps(&x, "*SYSTEM;\nok = 1;\nx = a<b<c;\n");
  CHECK(has_err_at(&x.d, 3, "chain"));
  ps_free(&x);
}

static void test_digit_string_flag(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx = 2 + 2.5 + 1k;\n");
  CHECK(x.d.nerrors == 0);
  const ast_expr *e = sys(&x, 0)->value; /* ((2 + 2.5) + 1k) */
  CHECK(e->args[0]->args[0]->digits == 1);
  CHECK(e->args[0]->args[1]->digits == 0);
  CHECK(e->args[1]->digits == 0);
  CHECK(e->args[1]->num == 1000);
  ps_free(&x);
}

static void test_expr_text(void) {
  pfix x;
  arena a;
  arena_init(&a);
  ps(&x, "*SYSTEM;\nx =   a + b*c  ;\ny = -(u) ^ 2;\nz = f( 1, 2 );\n");
  CHECK(x.d.nerrors == 0);
  CHECK_STR(ast_expr_text(sys(&x, 0)->value, &a), "a + b*c");
  CHECK_STR(ast_expr_text(sys(&x, 0)->value->args[1], &a), "b*c");
  CHECK_STR(ast_expr_text(sys(&x, 1)->value, &a), "-(u) ^ 2");
  CHECK_STR(ast_expr_text(sys(&x, 2)->value, &a), "f( 1, 2 )");
  CHECK(sys(&x, 0)->value->loc.line == 2);
  CHECK(sys(&x, 0)->value->loc.col == 7);
  ps_free(&x);
  arena_free(&a);
}

static void test_parse_expr_source(void) {
  mp_diags d;
  diag_init(&d);
  arena a;
  arena_init(&a);
  mp_source *s = diag_add_source(&d, "-D k", "2*pi", 4);
  ast_expr *e = parse_expr_source(s, &a, &d);
  CHECK(e != NULL);
  CHECK_STR(sx(e), "(* 2 pi)");
  CHECK(d.nerrors == 0);
  s = diag_add_source(&d, "-D k", "2 3", 3);
  CHECK(parse_expr_source(s, &a, &d) == NULL);
  CHECK(d.nerrors == 1);
  arena_free(&a);
  diag_free(&d);
}

/* ---- documentation comments ------------------------------------------------------------------------ */

static void test_doc_on_definition(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nm = 2; ::[kg] mass\ng = 9.81; :: gravity\nh = 1; : not a doc\n");
  CHECK(x.d.nerrors == 0);
  CHECK_STR(sys(&x, 0)->doc.unit, "kg");
  CHECK_STR(sys(&x, 0)->doc.text, "mass");
  CHECK(sys(&x, 1)->doc.unit == NULL);
  CHECK_STR(sys(&x, 1)->doc.text, "gravity");
  CHECK(sys(&x, 2)->doc.unit == NULL);
  CHECK(sys(&x, 2)->doc.text == NULL);
  ps_free(&x);
}

static void test_doc_last_name_on_line(void) {
  pfix x;
  ps(&x, "*SYSTEM;\na = 1; b = 2; ::[m] bee\n");
  CHECK(x.d.nerrors == 0);
  CHECK(sys(&x, 0)->doc.unit == NULL);
  CHECK_STR(sys(&x, 1)->doc.unit, "m");
  CHECK_STR(sys(&x, 1)->doc.text, "bee");
  ps_free(&x);
}

static void test_doc_on_element_and_block(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nspring > L Ay-By = 1/k; ::[m/N] compliance\nBI1 yA = v; :[m] position\n");
  CHECK(x.d.nerrors == 0);
  CHECK_STR(sys(&x, 0)->doc.unit, "m/N");
  CHECK_STR(sys(&x, 0)->doc.text, "compliance");
  CHECK_STR(sys(&x, 1)->doc.unit, "m");
  CHECK_STR(sys(&x, 1)->doc.text, "position");
  ps_free(&x);
}

static void test_doc_on_call_output(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nBI > @Int Ax, xA; :[m] position\n");
  CHECK(x.d.nerrors == 0);
  const ast_stmt *s = sys(&x, 0);
  CHECK(s && s->nactuals == 2);
  CHECK(s->actual_docs[0].unit == NULL);
  CHECK_STR(s->actual_docs[1].unit, "m");
  CHECK_STR(s->actual_docs[1].text, "position");
  ps_free(&x);
}

static void test_doc_on_print_items(void) {
  pfix x;
  ps(&x,
     "*SYSTEM;\nF1 = 1; F2 = 2; F3 = 3;\n*TR;\nTR 0 1;\n"
     "PRINT F1, F2, :[N] forces\n"
     "  F3;\n"
     "PRINT F1; :[N]\n");
  CHECK(x.d.nerrors == 0);
  const ast_astmt *s = ana(&x, 0, 1);
  CHECK(s && s->nitems == 3);
  CHECK(s->item_docs[0].unit == NULL);
  CHECK_STR(s->item_docs[1].unit, "N");
  CHECK_STR(s->item_docs[1].text, "forces");
  CHECK(s->item_docs[2].unit == NULL);
  s = ana(&x, 0, 2);
  CHECK(s && s->nitems == 1);
  CHECK_STR(s->item_docs[0].unit, "N");
  ps_free(&x);
}

static void test_title_in_file(void) {
  pfix x;
  ps(&x, "*: Body driven by given force*\n*SYSTEM;\nx = 1;\n");
  CHECK_STR(x.f->title, "Body driven by given force");
  CHECK(x.f->system_loc.line == 2);
  ps_free(&x);
}

/* ---- errors and recovery -------------------------------------------------------------------------- */

static void test_recovery_three_errors(void) {
  pfix x;
  ps(&x,
     "*SYSTEM;\n"     /* 1 */
     "a = 1;\n"       /* 2 */
     "b = ;\n"        /* 3 bad */
     "c = 2;\n"       /* 4 */
     "d > Q x = 1;\n" /* 5 bad: unknown type */
     "e = 3;\n"       /* 6 */
     "f = (1;\n"      /* 7 bad */
     "g = 4;\n");     /* 8 */
  CHECK(x.d.nerrors == 3);
  CHECK(dline(&x.d, 0) == 3);
  CHECK(dline(&x.d, 1) == 5);
  CHECK(dline(&x.d, 2) == 7);
  CHECK(has_err_at(&x.d, 5, "unknown element type 'Q'"));
  CHECK(has_err_at(&x.d, 7, "')'"));
  /* the good statements between them are all there, in order */
  const char *want[] = {"a", "c", "e", "g"};
  int k = 0;
  for (int i = 0; i < x.f->system.n && k < 4; i++)
    if (sys(&x, i)->name.name && strcmp(sys(&x, i)->name.name, want[k]) == 0) k++;
  CHECK(k == 4);
  /* and only they: the two bad definitions are not kept without a value */
  CHECK(x.f->system.n == 4);
  CHECK(stmts_complete(&x));
  ps_free(&x);
}

static void test_unknown_type_implicit(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nQ1 a-b = 1;\nok = 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "unknown element type"));
  CHECK(x.f->system.n == 1);
  ps_free(&x);
}

static void test_missing_semicolon_before_section(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nm = 2;\nball > C Ay = m\n*TR;\nTR 0 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "missing ';'"));
  CHECK(x.f->sections.n == 1);
  CHECK(ana(&x, 0, 0) && ana(&x, 0, 0)->kind == AN_TR);
  ps_free(&x);
  /* at the end of the file */
  ps(&x, "*SYSTEM;\nm = 2\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "missing ';'"));
  ps_free(&x);
}

static void test_errors_capped(void) {
  strbuf b = {0};
  sb_puts(&b, "*SYSTEM;\n");
  for (int i = 0; i < 25; i++) sb_printf(&b, "x%d = ;\n", i);
  pfix x;
  ps(&x, sb_str(&b));
  CHECK(x.d.nerrors == DIAG_MAX_ERRORS);
  CHECK(x.d.list.n == DIAG_MAX_ERRORS);
  CHECK(dline(&x.d, 19) == 21);
  ps_free(&x);
  sb_free(&b);
  /* lexical errors past the limit are counted as suppressed */
  sb_puts(&b, "*SYSTEM;\n");
  for (int i = 0; i < 25; i++) sb_printf(&b, "x%d = 3x;\n", i);
  ps(&x, sb_str(&b));
  CHECK(x.d.nerrors == DIAG_MAX_ERRORS);
  CHECK(x.d.list.n == DIAG_MAX_ERRORS);
  CHECK(x.d.suppressed == 5);
  ps_free(&x);
  sb_free(&b);
}

static void test_chained_comparison_recovers(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx = a<b<c;\ny = 1;\n");
  CHECK(x.d.nerrors == 1);
  const ast_stmt *last = sys(&x, x.f->system.n - 1);
  CHECK(last && strcmp(last->name.name, "y") == 0);
  CHECK(stmts_complete(&x));
  ps_free(&x);
}

static void test_no_system_section(void) {
  pfix x;
  ps(&x, "x = 1;\n");
  CHECK(x.d.nerrors >= 1);
  CHECK(has_msg(&x.d, "SYSTEM"));
  ps_free(&x);
}

static void test_two_system_sections(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nx = 1;\n*SYSTEM;\ny = 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, "SYSTEM"));
  ps_free(&x);
}

static void test_section_before_system(void) {
  pfix x;
  ps(&x, "*TR;\nTR 0 1;\n*SYSTEM;\nx = 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 1, "before"));
  ps_free(&x);
}

static void test_three_pole_pairs(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nT1 > T a-b, c-d, e-f = 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "pole pair"));
  ps_free(&x);
}

static void test_element_missing_equals(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nmass > C Ay 2;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "'='"));
  ps_free(&x);
}

static void test_leading_zero_node(void) {
  pfix x;
  ps(&x, "*SYSTEM;\nC1 > C 01 = 1;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "leading zero"));
  ps_free(&x);
}

static void test_call_without_instance_name(void) {
  pfix x;
  ps(&x, "*SYSTEM;\n@Int a, b;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 2, "instance name"));
  ps_free(&x);
}

static void test_library_rejects_system(void) {
  mp_diags d;
  diag_init(&d);
  arena a;
  arena_init(&a);
  const char *text = "Sub a;\nG a = 1;\nEO@;\n*SYSTEM;\n";
  mp_source *s = diag_add_source(&d, "Sub.dyn", text, strlen(text));
  ast_file *f = parse_source(s, 1, &a, &d);
  CHECK(d.nerrors == 1);
  CHECK(has_err_at(&d, 4, "library"));
  CHECK(f->submodels.n == 1);
  arena_free(&a);
  diag_free(&d);
  diag_init(&d);
  arena_init(&a);
  s = diag_add_source(&d, "Sub.dyn", text, strlen(text) - 9);
  f = parse_source(s, 1, &a, &d);
  CHECK(d.nerrors == 0);
  CHECK(f->submodels.n == 1);
  CHECK(f->has_system == 0);
  arena_free(&a);
  diag_free(&d);
}

int main(void) {
  test_definition();
  test_explicit_element();
  test_element_typed_by_name();
  test_element_type_codes();
  test_element_named_like_other_type();
  test_four_pole();
  test_nullor_without_value();
  test_mutual_inductance();
  test_bt_block();
  test_call_positional();
  test_call_named();
  test_call_actual_with_division();
  test_call_without_actuals();
  test_tab_inline();
  test_tab_file();
  test_lin_keys();
  test_pol();
  test_sysvar_and_equations();
  test_selector_lhs_is_equation();
  test_submodel_int_header();
  test_submodel_params();
  test_submodel_missing_eo();
  test_sections();
  test_dc();
  test_tr();
  test_tr_one_expression_is_error();
  test_ic();
  test_print_forms();
  test_sweep();
  test_fourier();
  test_opt();
  test_ac_section();
  test_pz_tra_fre_sections();
  test_statement_in_wrong_section();
  test_dc_sweep_value_count();
  test_ac_lin_needs_points();
  test_number_list_space_paren();
  test_end_section_ends_file();
  test_title_one_trailing_star();
  test_ufunc_kind_any_case();
  test_statements_share_a_line();
  test_precedence();
  test_calls_and_names();
  test_comparison_not_associative();
  test_digit_string_flag();
  test_expr_text();
  test_parse_expr_source();
  test_doc_on_definition();
  test_doc_last_name_on_line();
  test_doc_on_element_and_block();
  test_doc_on_call_output();
  test_doc_on_print_items();
  test_title_in_file();
  test_recovery_three_errors();
  test_unknown_type_implicit();
  test_missing_semicolon_before_section();
  test_errors_capped();
  test_chained_comparison_recovers();
  test_no_system_section();
  test_two_system_sections();
  test_section_before_system();
  test_three_pole_pairs();
  test_element_missing_equals();
  test_leading_zero_node();
  test_call_without_instance_name();
  test_library_rejects_system();
  return test_summary("test_parse");
}
