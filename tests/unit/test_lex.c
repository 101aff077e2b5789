/* test_lex.c — unit tests of the lexer (src/lex.c, language.md section 1): numbers and scale
 * suffixes, punctuation, names and selectors, strings, comments and documentation comments,
 * title lines, section headers, positions and the space_before flags.
 */
#include <stdlib.h>
#include <string.h>

#include "ast.h"
#include "lex.h"
#include "test.h"

#define PI_TEXT 3.14159265358979323846

/* ---- helpers -------------------------------------------------------------------------------- */

typedef struct lexfix {
  mp_diags d;
  arena a;
  mp_source *src;
  lex_result r;
} lexfix;

static void lx(lexfix *f, const char *text) {
  diag_init(&f->d);
  arena_init(&f->a);
  f->src = diag_add_source(&f->d, "t.dyn", text, strlen(text));
  lex_source(f->src, &f->a, &f->d, &f->r);
}

static void lx_free(lexfix *f) {
  lex_result_free(&f->r);
  arena_free(&f->a);
  diag_free(&f->d);
}

static const token *tok(const lexfix *f, int i) { return &f->r.toks.v[i]; }

/* The value of a source that is exactly one number and lexes without error; NAN otherwise. */
static double num_of(const char *text) {
  lexfix f;
  lx(&f, text);
  double v = NAN;
  if (f.d.nerrors == 0 && f.r.toks.n == 2 && tok(&f, 0)->kind == T_NUM && tok(&f, 1)->kind == T_EOF)
    v = tok(&f, 0)->num;
  lx_free(&f);
  return v;
}

/* Number of errors lexing text. */
static int errors_of(const char *text) {
  lexfix f;
  lx(&f, text);
  int n = f.d.nerrors;
  lx_free(&f);
  return n;
}

/* The token kinds of text are exactly kinds[0..n) followed by T_EOF. */
static int kinds_are(const char *text, const int *kinds, int n) {
  lexfix f;
  lx(&f, text);
  int ok = f.r.toks.n == n + 1 && tok(&f, n)->kind == T_EOF;
  for (int i = 0; ok && i < n; i++) ok = tok(&f, i)->kind == kinds[i];
  lx_free(&f);
  return ok;
}

/* Does some diagnostic of d contain sub? */
static int has_msg(const mp_diags *d, const char *sub) {
  for (int i = 0; i < d->list.n; i++)
    if (strstr(d->list.v[i].msg, sub)) return 1;
  return 0;
}

/* Is there an error at line (and col, when col > 0) whose message contains sub (when not NULL)? */
static int has_err_at(const mp_diags *d, int line, int col, const char *sub) {
  for (int i = 0; i < d->list.n; i++) {
    const mp_diag *g = &d->list.v[i];
    if (g->severity == DIAG_ERROR && g->loc.line == line && (col <= 0 || g->loc.col == col) &&
        (!sub || strstr(g->msg, sub)))
      return 1;
  }
  return 0;
}

/* Line and column of diagnostic i, -1 when there is none. */
static int dline(const mp_diags *d, int i) { return i < d->list.n ? d->list.v[i].loc.line : -1; }
static int dcol(const mp_diags *d, int i) { return i < d->list.n ? d->list.v[i].loc.col : -1; }

/* The whole front end's errors for a problem text (lexer and parser). */
typedef struct parsefix {
  mp_diags d;
  arena a;
  ast_file *f;
} parsefix;

static void ps(parsefix *x, const char *text) {
  diag_init(&x->d);
  arena_init(&x->a);
  mp_source *src = diag_add_source(&x->d, "t.dyn", text, strlen(text));
  x->f = parse_source(src, 0, &x->a, &x->d);
}

static void ps_free(parsefix *x) {
  arena_free(&x->a);
  diag_free(&x->d);
}

/* ---- numbers -------------------------------------------------------------------------------- */

static void test_suffix_values(void) {
  CHECK_NEAR(num_of("1f"), 1e-15, 0, 1e-15);
  CHECK_NEAR(num_of("1p"), 1e-12, 0, 1e-15);
  CHECK_NEAR(num_of("1n"), 1e-9, 0, 1e-15);
  CHECK_NEAR(num_of("1u"), 1e-6, 0, 1e-15);
  CHECK_NEAR(num_of("5m"), 5e-3, 0, 1e-15);
  CHECK_NEAR(num_of("15.8k"), 15800, 0, 1e-15);
  CHECK_NEAR(num_of("2.63me"), 2.63e6, 0, 1e-15);
  CHECK_NEAR(num_of("2meg"), 2e6, 0, 1e-15);
  CHECK_NEAR(num_of("3g"), 3e9, 0, 1e-15);
  CHECK_NEAR(num_of("4t"), 4e12, 0, 1e-15);
  CHECK(num_of("2pi") == 2 * PI_TEXT);
  CHECK(num_of("1pi") == PI_TEXT);
  CHECK(num_of("0.5pi") == 0.5 * PI_TEXT);
}

static void test_suffix_any_case(void) {
  CHECK_NEAR(num_of("1F"), 1e-15, 0, 1e-15);
  CHECK_NEAR(num_of("1P"), 1e-12, 0, 1e-15);
  CHECK_NEAR(num_of("1N"), 1e-9, 0, 1e-15);
  CHECK_NEAR(num_of("1U"), 1e-6, 0, 1e-15);
  CHECK_NEAR(num_of("5M"), 5e-3, 0, 1e-15); /* M is milli too */
  CHECK_NEAR(num_of("15.8K"), 15800, 0, 1e-15);
  CHECK_NEAR(num_of("2.63ME"), 2.63e6, 0, 1e-15);
  CHECK_NEAR(num_of("2.63Me"), 2.63e6, 0, 1e-15);
  CHECK_NEAR(num_of("2MEG"), 2e6, 0, 1e-15);
  CHECK_NEAR(num_of("2mEg"), 2e6, 0, 1e-15);
  CHECK_NEAR(num_of("3G"), 3e9, 0, 1e-15);
  CHECK_NEAR(num_of("4T"), 4e12, 0, 1e-15);
  CHECK(num_of("2PI") == 2 * PI_TEXT);
  CHECK(num_of("2Pi") == 2 * PI_TEXT);
}

static void test_longest_suffix_wins(void) {
  /* meg before me before m; pi before p */
  CHECK_NEAR(num_of("2meg"), 2e6, 0, 1e-15);
  CHECK_NEAR(num_of("2me"), 2e6, 0, 1e-15);
  CHECK_NEAR(num_of("2m"), 2e-3, 0, 1e-15);
  CHECK_NEAR(num_of("2p"), 2e-12, 0, 1e-15);
  CHECK(num_of("2pi") == 2 * PI_TEXT);
}

static void test_exponents(void) {
  CHECK(num_of("1e3") == 1000);
  CHECK(num_of("1E3") == 1000);
  CHECK(num_of("1E-3") == 1e-3);
  CHECK(num_of("1e+3") == 1000);
  CHECK(num_of("2.5e+2k") == 250000);
  CHECK(num_of("1.5e2") == 150);
  CHECK_NEAR(num_of("3e-2m"), 3e-5, 0, 1e-15);
}

static void test_plain_numbers(void) {
  CHECK(num_of(".5") == 0.5);
  CHECK(num_of("0.25") == 0.25);
  CHECK(num_of("123") == 123);
  CHECK(num_of("0") == 0);
  CHECK(num_of("007") == 7);
  CHECK(num_of("9.81") == 9.81);
  CHECK(num_of(".5e1") == 5);
}

static void test_digit_string_token(void) {
  lexfix f;
  lx(&f, "12");
  CHECK(f.r.toks.n == 2);
  CHECK(tok(&f, 0)->kind == T_NUM);
  CHECK(tok(&f, 0)->num == 12);
  CHECK(tok(&f, 0)->beg == 0);
  CHECK(tok(&f, 0)->end == 2);
  lx_free(&f);
}

static void test_number_errors(void) {
  CHECK(errors_of("3x") > 0);
  CHECK(errors_of("1e") > 0);
  CHECK(errors_of("2mx") > 0);
  CHECK(errors_of("2.x") > 0);
  CHECK(errors_of("1e3x") > 0);
  CHECK(errors_of("2megs") > 0);
  CHECK(errors_of("1pix") > 0);
  CHECK(errors_of("3_") > 0);
  /* a space ends the number: 3 x is a number and a name */
  CHECK(errors_of("3 x") == 0);
}

static void test_number_error_position(void) {
  lexfix f;
  lx(&f, "a = 1;\nb = 3x;\n");
  CHECK(f.d.nerrors == 1);
  CHECK(f.d.list.n == 1);
  CHECK(dline(&f.d, 0) == 2);
  CHECK(dcol(&f.d, 0) == 5);
  CHECK(has_msg(&f.d, "invalid number"));
  CHECK(has_msg(&f.d, "3x"));
  lx_free(&f);

  lx(&f, "x = 1;\n\n  y = 1e;");
  CHECK(f.d.nerrors == 1);
  CHECK(dline(&f.d, 0) == 3);
  CHECK(dcol(&f.d, 0) == 7);
  lx_free(&f);

  lx(&f, "c = 2mx;");
  CHECK(f.d.nerrors == 1);
  CHECK(dline(&f.d, 0) == 1);
  CHECK(dcol(&f.d, 0) == 5);
  CHECK(has_msg(&f.d, "2mx"));
  lx_free(&f);
}

static void test_bad_number_skipped(void) {
  /* lexing goes on after the bad number, which still yields one number token */
  static const int k[] = {T_NUM, T_PLUS, T_NUM};
  CHECK(kinds_are("3x + 1", k, 3));
  lexfix f;
  lx(&f, "3x + 1");
  CHECK(f.d.nerrors == 1);
  CHECK(tok(&f, 2)->num == 1);
  lx_free(&f);
}

/* ---- punctuation ------------------------------------------------------------------------------ */

static void test_every_punctuation(void) {
  static const int k[] = {T_SEMI, T_COMMA, T_LPAREN, T_RPAREN, T_ASSIGN, T_LT, T_LE, T_GT, T_GE, T_EQ,
                          T_NE,   T_NE,    T_PLUS,   T_MINUS,  T_STAR,   T_SLASH, T_CARET, T_BANG, T_PERCENT,
                          T_AMP,  T_BAR};
  CHECK(kinds_are("; , ( ) = < <= > >= == <> != + - * / ^ ! % & |", k, 21));
  lexfix f;
  lx(&f, "; , ( ) = < <= > >= == <> != + - * / ^ ! % & |");
  CHECK(f.d.nerrors == 0);
  lx_free(&f);
}

static void test_punctuation_without_spaces(void) {
  static const int k1[] = {T_IDENT, T_LE, T_IDENT};
  CHECK(kinds_are("a<=b", k1, 3));
  static const int k2[] = {T_IDENT, T_NE, T_IDENT};
  CHECK(kinds_are("a<>b", k2, 3));
  CHECK(kinds_are("a!=b", k2, 3));
  static const int k3[] = {T_IDENT, T_EQ, T_IDENT};
  CHECK(kinds_are("a==b", k3, 3));
  static const int k4[] = {T_BANG, T_IDENT};
  CHECK(kinds_are("!a", k4, 2));
  static const int k5[] = {T_IDENT, T_GE, T_NUM, T_AMP, T_IDENT, T_LT, T_NUM};
  CHECK(kinds_are("x>=1&y<2", k5, 7));
  static const int k6[] = {T_LE, T_GT};
  CHECK(kinds_are("<=>", k6, 2));
  static const int k7[] = {T_ASSIGN, T_ASSIGN};
  CHECK(kinds_are("= =", k7, 2));
}

static void test_unexpected_character(void) {
  lexfix f;
  lx(&f, "a = $b;");
  CHECK(f.d.nerrors == 1);
  CHECK(dcol(&f.d, 0) == 5);
  CHECK(has_msg(&f.d, "unexpected character"));
  /* lexing goes on: a = b ; */
  CHECK(f.r.toks.n == 5);
  lx_free(&f);
  CHECK(errors_of("x # y") == 1);
  CHECK(errors_of("@") == 1);
}

/* ---- names and selectors ---------------------------------------------------------------------- */

static void test_identifiers(void) {
  lexfix f;
  lx(&f, "mass _x2 car.spring car.wheel.tyre");
  CHECK(f.d.nerrors == 0);
  CHECK(f.r.toks.n == 5);
  CHECK(tok(&f, 0)->kind == T_IDENT);
  CHECK_STR(tok(&f, 0)->text, "mass");
  CHECK(tok(&f, 0)->sel == SEL_NONE);
  CHECK_STR(tok(&f, 1)->text, "_x2");
  CHECK_STR(tok(&f, 2)->text, "car.spring");
  CHECK(tok(&f, 2)->sel == SEL_NONE);
  CHECK_STR(tok(&f, 3)->text, "car.wheel.tyre");
  lx_free(&f);
}

static void test_selectors(void) {
  static const char *src[] = {"V.x", "I.x", "VD.x", "ID.x", "V2.x", "I2.x", "VD2.x", "ID2.x"};
  static const int sel[] = {SEL_V, SEL_I, SEL_VD, SEL_ID, SEL_V2, SEL_I2, SEL_VD2, SEL_ID2};
  for (int i = 0; i < 8; i++) {
    lexfix f;
    lx(&f, src[i]);
    CHECK(f.d.nerrors == 0);
    CHECK(f.r.toks.n == 2);
    CHECK(tok(&f, 0)->kind == T_IDENT);
    CHECK(tok(&f, 0)->sel == sel[i]);
    CHECK_STR(tok(&f, 0)->text, "x");
    lx_free(&f);
  }
  CHECK_STR(sel_names[SEL_VD2], "VD2");
  CHECK_STR(sel_names[SEL_NONE], "");
}

static void test_selectors_any_case(void) {
  lexfix f;
  lx(&f, "vd.Ay i.fric v.x");
  CHECK(tok(&f, 0)->sel == SEL_VD);
  CHECK_STR(tok(&f, 0)->text, "Ay");
  CHECK(tok(&f, 1)->sel == SEL_I);
  CHECK_STR(tok(&f, 1)->text, "fric");
  CHECK(tok(&f, 2)->sel == SEL_V);
  lx_free(&f);
}

static void test_selector_with_dotted_name(void) {
  lexfix f;
  lx(&f, "V.car.spring I.car.wheel.tyre");
  CHECK(tok(&f, 0)->sel == SEL_V);
  CHECK_STR(tok(&f, 0)->text, "car.spring");
  CHECK(tok(&f, 1)->sel == SEL_I);
  CHECK_STR(tok(&f, 1)->text, "car.wheel.tyre");
  lx_free(&f);
}

static void test_selector_digit_node(void) {
  lexfix f;
  lx(&f, "V.2 + VD.10");
  CHECK(f.d.nerrors == 0);
  CHECK(f.r.toks.n == 4);
  CHECK(tok(&f, 0)->kind == T_IDENT);
  CHECK(tok(&f, 0)->sel == SEL_V);
  CHECK_STR(tok(&f, 0)->text, "2");
  CHECK(tok(&f, 2)->sel == SEL_VD);
  CHECK_STR(tok(&f, 2)->text, "10");
  lx_free(&f);
}

static void test_selector_words_as_plain_names(void) {
  /* v(time): a plain name v followed by '(' */
  lexfix f;
  lx(&f, "v(time)");
  CHECK(f.d.nerrors == 0);
  CHECK(f.r.toks.n == 5);
  CHECK(tok(&f, 0)->kind == T_IDENT);
  CHECK(tok(&f, 0)->sel == SEL_NONE);
  CHECK_STR(tok(&f, 0)->text, "v");
  CHECK(tok(&f, 1)->kind == T_LPAREN);
  CHECK_STR(tok(&f, 2)->text, "time");
  CHECK(tok(&f, 3)->kind == T_RPAREN);
  lx_free(&f);
  /* V alone, and a name that only starts like a selector */
  lx(&f, "V I VD Vx.y");
  CHECK(f.d.nerrors == 0);
  CHECK(tok(&f, 0)->sel == SEL_NONE);
  CHECK_STR(tok(&f, 0)->text, "V");
  CHECK(tok(&f, 1)->sel == SEL_NONE);
  CHECK(tok(&f, 2)->sel == SEL_NONE);
  CHECK(tok(&f, 3)->sel == SEL_NONE);
  CHECK_STR(tok(&f, 3)->text, "Vx.y");
  lx_free(&f);
}

static void test_eo_token(void) {
  static const int k[] = {T_EO, T_SEMI};
  CHECK(kinds_are("EO@;", k, 2));
  CHECK(kinds_are("eo@;", k, 2));
  static const int k2[] = {T_IDENT};
  CHECK(kinds_are("EO", k2, 1));
}

static void test_at_token(void) {
  lexfix f;
  lx(&f, "BI > @Int f, phi;");
  CHECK(f.d.nerrors == 0);
  CHECK(tok(&f, 2)->kind == T_AT);
  CHECK_STR(tok(&f, 2)->text, "Int");
  CHECK(tok(&f, 2)->col == 6);
  CHECK(tok(&f, 3)->kind == T_IDENT);
  lx_free(&f);
  lx(&f, "x > @ Int a;");
  CHECK(f.d.nerrors == 1);
  CHECK(has_msg(&f.d, "'@'"));
  lx_free(&f);
}

/* ---- strings ------------------------------------------------------------------------------------ */

static void test_strings(void) {
  lexfix f;
  lx(&f, "FILE \"x.csv\" \"a:b\" c");
  CHECK(f.d.nerrors == 0);
  CHECK(f.r.toks.n == 5);
  CHECK(tok(&f, 1)->kind == T_STRING);
  CHECK_STR(tok(&f, 1)->text, "x.csv");
  CHECK(tok(&f, 2)->kind == T_STRING);
  CHECK_STR(tok(&f, 2)->text, "a:b"); /* a ':' inside a string is text */
  CHECK(tok(&f, 3)->kind == T_IDENT);
  CHECK(f.r.docs.n == 0);
  lx_free(&f);
}

static void test_unterminated_string(void) {
  lexfix f;
  lx(&f, "f /tab/ FILE \"x.csv;\nb = 1;");
  CHECK(f.d.nerrors == 1);
  CHECK(dline(&f.d, 0) == 1);
  CHECK(dcol(&f.d, 0) == 14);
  CHECK(has_msg(&f.d, "unterminated string"));
  lx_free(&f);
}

/* ---- comments and documentation ---------------------------------------------------------------- */

static void test_comment_dropped(void) {
  static const int k[] = {T_IDENT, T_ASSIGN, T_NUM, T_SEMI, T_IDENT};
  CHECK(kinds_are("a = 1; : a comment = 3 ; \nb", k, 5));
  lexfix f;
  lx(&f, "a = 1; : a plain comment\nb");
  CHECK(f.r.docs.n == 0);
  CHECK(f.d.nerrors == 0);
  lx_free(&f);
  /* a comment inside a statement that continues on the next line */
  static const int k2[] = {T_IDENT, T_ASSIGN, T_NUM, T_PLUS, T_NUM, T_SEMI};
  CHECK(kinds_are("a = 1 + : first part\n 2;", k2, 6));
}

static void test_doc_double_colon_unit(void) {
  lexfix f;
  lx(&f, "m = 2; ::[kg] mass");
  CHECK(f.r.docs.n == 1);
  const doc_comment *dc = &f.r.docs.v[0];
  CHECK_STR(dc->unit, "kg");
  CHECK_STR(dc->text, "mass");
  CHECK(dc->is_double == 1);
  CHECK(dc->whole_line == 0);
  CHECK(dc->line == 1);
  CHECK(dc->col == 8);
  CHECK(f.r.toks.n == 5); /* m = 2 ; EOF */
  lx_free(&f);
}

static void test_doc_space_before_unit(void) {
  lexfix f;
  lx(&f, "tf = 2; :: [s] final time  ");
  CHECK(f.r.docs.n == 1);
  CHECK_STR(f.r.docs.v[0].unit, "s");
  CHECK_STR(f.r.docs.v[0].text, "final time");
  lx_free(&f);
}

static void test_doc_single_colon_unit(void) {
  lexfix f;
  lx(&f, "BI > @Int Ax, xA; :[m] position");
  CHECK(f.r.docs.n == 1);
  CHECK_STR(f.r.docs.v[0].unit, "m");
  CHECK_STR(f.r.docs.v[0].text, "position");
  CHECK(f.r.docs.v[0].is_double == 0);
  lx_free(&f);
}

static void test_plain_comment_not_doc(void) {
  lexfix f;
  lx(&f, "x = 1; : text\ny = 2; :REC");
  CHECK(f.r.docs.n == 0);
  lx_free(&f);
}

static void test_doc_without_unit(void) {
  lexfix f;
  lx(&f, "Int in,   ::input\n    out / ::output\n");
  CHECK(f.r.docs.n == 2);
  CHECK(f.r.docs.v[0].unit == NULL);
  CHECK_STR(f.r.docs.v[0].text, "input");
  CHECK(f.r.docs.v[0].line == 1);
  CHECK(f.r.docs.v[1].unit == NULL);
  CHECK_STR(f.r.docs.v[1].text, "output");
  CHECK(f.r.docs.v[1].line == 2);
  lx_free(&f);
}

static void test_doc_whole_line(void) {
  lexfix f;
  lx(&f, "   :: Integrator block\nInt in;");
  CHECK(f.r.docs.n == 1);
  CHECK(f.r.docs.v[0].whole_line == 1);
  CHECK(f.r.docs.v[0].col == 4);
  CHECK_STR(f.r.docs.v[0].text, "Integrator block");
  lx_free(&f);
}

static void test_doc_unit_only(void) {
  lexfix f;
  lx(&f, "x = 1; ::[N.s/m]");
  CHECK(f.r.docs.n == 1);
  CHECK_STR(f.r.docs.v[0].unit, "N.s/m");
  CHECK_STR(f.r.docs.v[0].text, "");
  lx_free(&f);
}

/* ---- title lines ---------------------------------------------------------------------------------- */

static void test_title(void) {
  lexfix f;
  lx(&f, "*: Body driven by given force*\n*SYSTEM;\n");
  CHECK(f.d.nerrors == 0);
  CHECK_STR(f.r.title, "Body driven by given force");
  CHECK(f.r.title_line == 1);
  CHECK(f.r.toks.n == 2); /* the title makes no token: *SYSTEM; EOF */
  CHECK(tok(&f, 0)->kind == T_SECTION);
  lx_free(&f);
}

static void test_title_keeps_colons(void) {
  lexfix f;
  lx(&f, "*: Car towing: Fig. 1.10 :REC\n");
  CHECK_STR(f.r.title, "Car towing: Fig. 1.10 :REC");
  CHECK(f.r.docs.n == 0);
  lx_free(&f);
}

static void test_first_title_wins(void) {
  lexfix f;
  lx(&f, ": a comment\n  *: First title *  \n*: Second title\n");
  CHECK(f.d.nerrors == 0);
  CHECK_STR(f.r.title, "First title");
  CHECK(f.r.title_line == 2);
  lx_free(&f);
}

static void test_no_title(void) {
  lexfix f;
  lx(&f, "*SYSTEM;\nx = 1;");
  CHECK(f.r.title == NULL);
  lx_free(&f);
}

/* ---- section headers --------------------------------------------------------------------------------- */

static void test_section_headers(void) {
  lexfix f;
  lx(&f, "*SYSTEM;\n*TR;\n*AC;\n*PZ;\n*TRA;\n*FRE;\n");
  CHECK(f.d.nerrors == 0);
  CHECK(f.r.toks.n == 7);
  static const int sects[] = {SEC_SYSTEM, SEC_TR, SEC_AC, SEC_PZ, SEC_TRA, SEC_FRE};
  for (int i = 0; i < 6; i++) {
    CHECK(tok(&f, i)->kind == T_SECTION);
    CHECK(tok(&f, i)->sect == sects[i]);
    CHECK(tok(&f, i)->line == i + 1);
    CHECK(tok(&f, i)->col == 1);
  }
  CHECK_STR(tok(&f, 0)->text, "SYSTEM");
  lx_free(&f);
}

static void test_section_case_insensitive(void) {
  lexfix f;
  lx(&f, "*system;\n*tr;\n*Tra;\n");
  CHECK(f.d.nerrors == 0);
  CHECK(tok(&f, 0)->sect == SEC_SYSTEM);
  CHECK(tok(&f, 1)->sect == SEC_TR);
  CHECK_STR(tok(&f, 1)->text, "tr");
  CHECK(tok(&f, 2)->sect == SEC_TRA);
  lx_free(&f);
}

static void test_section_then_statement_same_line(void) {
  static const int k[] = {T_SECTION, T_IDENT, T_NUM, T_IDENT, T_SEMI};
  CHECK(kinds_are("*TR; TR 0 tf;", k, 5));
}

static void test_end_stops_lexing(void) {
  lexfix f;
  lx(&f, "*SYSTEM;\nx = 1;\n*END;\n$$$ 3x \"unterminated\n*FOO;\n");
  CHECK(f.d.nerrors == 0);
  CHECK(f.r.toks.n == 7); /* *SYSTEM x = 1 ; *END EOF */
  CHECK(tok(&f, 5)->kind == T_SECTION);
  CHECK(tok(&f, 5)->sect == SEC_END);
  CHECK(tok(&f, 6)->kind == T_EOF);
  lx_free(&f);
}

static void test_unknown_section(void) {
  /* *FOO is an error of the front end (the lexer or the parser may report it) */
  parsefix x;
  ps(&x, "*SYSTEM;\nx = 1;\n*FOO;\n");
  CHECK(x.d.nerrors == 1);
  CHECK(has_err_at(&x.d, 3, 1, "unknown section"));
  CHECK(has_err_at(&x.d, 3, 1, "FOO"));
  ps_free(&x);
  /* the lexer itself never makes a known section of it */
  lexfix f;
  lx(&f, "*FOO;\n");
  int known = 0;
  for (int i = 0; i < f.r.toks.n; i++)
    if (tok(&f, i)->kind == T_SECTION && tok(&f, i)->sect <= SEC_END) known = 1;
  CHECK(known == 0);
  lx_free(&f);
}

static void test_star_at_line_start_not_header(void) {
  /* a '*' that starts a line but no header: the statement before it lacks its ';' */
  parsefix x;
  ps(&x, "*SYSTEM;\na = 1;\nb = a\n  *(c);\n");
  CHECK(x.d.nerrors >= 1);
  CHECK(has_err_at(&x.d, 3, 0, "missing ';'") || has_err_at(&x.d, 4, 3, "missing"));
  ps_free(&x);
  lexfix f;
  lx(&f, "*SYSTEM;\na = b\n  *(c);\n");
  CHECK(f.d.nerrors == 1);
  CHECK(dline(&f.d, 0) == 3);
  CHECK(dcol(&f.d, 0) == 3);
  CHECK(has_msg(&f.d, "';'"));
  lx_free(&f);
}

static void test_star_name_continuation_missing_semicolon(void) {
  /* `* c` at the start of a line is a (bad) section header; the open statement before it is
     reported as missing its ';' (language.md 1, "Stars") */
  parsefix x;
  ps(&x, "*SYSTEM;\nm = 2; g = 1;\nFg > J Ay = m\n  *g;\nz = 3;\n");
  CHECK(x.d.nerrors >= 1);
  CHECK(has_err_at(&x.d, 3, 0, "missing ';'"));
  ps_free(&x);
  ps(&x, "*SYSTEM;\na = 1;\nb = a\n  * c;\nc = 1;\n");
  CHECK(has_err_at(&x.d, 3, 0, "missing ';'"));
  ps_free(&x);
}

static void test_section_missing_semicolon(void) {
  lexfix f;
  lx(&f, "*SYSTEM;\n*TR\nTR 0 1;");
  CHECK(f.d.nerrors == 1);
  CHECK(dline(&f.d, 0) == 2);
  CHECK(has_msg(&f.d, "missing ';'"));
  lx_free(&f);
}

static void test_star_mid_line(void) {
  static const int k[] = {T_IDENT, T_ASSIGN, T_IDENT, T_STAR, T_IDENT, T_SEMI};
  CHECK(kinds_are("x = a * b;", k, 6));
  CHECK(kinds_are("x = a*b;", k, 6));
  /* after a comment line: still the start of a fresh line only for the next line */
  static const int k2[] = {T_NUM, T_STAR, T_NUM};
  CHECK(kinds_are("2 : c\n\n 3*4", (int[]){T_NUM, T_NUM, T_STAR, T_NUM}, 4));
  CHECK(kinds_are("2*3", k2, 3));
}

/* ---- positions and flags -------------------------------------------------------------------------- */

static void test_line_and_column(void) {
  lexfix f;
  lx(&f, "a = 1;\n  bb = 22;\n\n\tc");
  CHECK(tok(&f, 0)->line == 1);
  CHECK(tok(&f, 0)->col == 1);
  CHECK(tok(&f, 2)->col == 5);
  CHECK(tok(&f, 4)->line == 2);
  CHECK(tok(&f, 4)->col == 3);
  CHECK_STR(tok(&f, 4)->text, "bb");
  CHECK(tok(&f, 6)->line == 2);
  CHECK(tok(&f, 6)->col == 8);
  CHECK(tok(&f, 6)->num == 22);
  CHECK(tok(&f, 8)->line == 4);
  CHECK(tok(&f, 8)->col == 2);
  CHECK(tok(&f, 9)->kind == T_EOF);
  CHECK(tok(&f, 9)->line == 4);
  lx_free(&f);
}

static void test_byte_offsets(void) {
  lexfix f;
  lx(&f, "abc = 12;");
  CHECK(tok(&f, 0)->beg == 0);
  CHECK(tok(&f, 0)->end == 3);
  CHECK(tok(&f, 1)->beg == 4);
  CHECK(tok(&f, 1)->end == 5);
  CHECK(tok(&f, 2)->beg == 6);
  CHECK(tok(&f, 2)->end == 8);
  lx_free(&f);
  lx(&f, "x<=V.ab");
  CHECK(tok(&f, 1)->beg == 1);
  CHECK(tok(&f, 1)->end == 3);
  CHECK(tok(&f, 2)->beg == 3); /* the selector is part of the token's span */
  CHECK(tok(&f, 2)->end == 7);
  lx_free(&f);
}

static void test_space_before(void) {
  lexfix f;
  lx(&f, "a+b (c :x\nd)");
  CHECK(tok(&f, 0)->space_before == 1); /* start of the source */
  CHECK(tok(&f, 1)->space_before == 0);
  CHECK(tok(&f, 2)->space_before == 0);
  CHECK(tok(&f, 3)->space_before == 1);
  CHECK(tok(&f, 4)->space_before == 0);
  CHECK(tok(&f, 5)->space_before == 1); /* after a comment and a newline */
  CHECK(tok(&f, 6)->space_before == 0);
  lx_free(&f);
  lx(&f, "PRINT(5) x; PRINT (5)");
  CHECK(tok(&f, 1)->kind == T_LPAREN);
  CHECK(tok(&f, 1)->space_before == 0);
  CHECK(tok(&f, 7)->kind == T_LPAREN);
  CHECK(tok(&f, 7)->space_before == 1);
  lx_free(&f);
}

static void test_empty_source(void) {
  lexfix f;
  lx(&f, "");
  CHECK(f.d.nerrors == 0);
  CHECK(f.r.toks.n == 1);
  CHECK(tok(&f, 0)->kind == T_EOF);
  CHECK(f.r.docs.n == 0);
  lx_free(&f);
}

static void test_tok_kind_names(void) {
  CHECK_STR(tok_kind_name(T_SEMI), "';'");
  CHECK_STR(tok_kind_name(T_NUM), "number");
  CHECK_STR(tok_kind_name(T_NE), "'<>'");
  CHECK_STR(tok_kind_name(T_BAR), "'|'");
  CHECK_STR(sec_names[SEC_FRE], "FRE");
}

int main(void) {
  test_suffix_values();
  test_suffix_any_case();
  test_longest_suffix_wins();
  test_exponents();
  test_plain_numbers();
  test_digit_string_token();
  test_number_errors();
  test_number_error_position();
  test_bad_number_skipped();
  test_every_punctuation();
  test_punctuation_without_spaces();
  test_unexpected_character();
  test_identifiers();
  test_selectors();
  test_selectors_any_case();
  test_selector_with_dotted_name();
  test_selector_digit_node();
  test_selector_words_as_plain_names();
  test_eo_token();
  test_at_token();
  test_strings();
  test_unterminated_string();
  test_comment_dropped();
  test_doc_double_colon_unit();
  test_doc_space_before_unit();
  test_doc_single_colon_unit();
  test_plain_comment_not_doc();
  test_doc_without_unit();
  test_doc_whole_line();
  test_doc_unit_only();
  test_title();
  test_title_keeps_colons();
  test_first_title_wins();
  test_no_title();
  test_section_headers();
  test_section_case_insensitive();
  test_section_then_statement_same_line();
  test_end_stops_lexing();
  test_unknown_section();
  test_star_at_line_start_not_header();
  test_star_name_continuation_missing_semicolon();
  test_section_missing_semicolon();
  test_star_mid_line();
  test_line_and_column();
  test_byte_offsets();
  test_space_before();
  test_empty_source();
  test_tok_kind_names();
  return test_summary("test_lex");
}
