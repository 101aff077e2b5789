/* parse.c — tokens to syntax tree (language.md sections 2-5, analyses.md sections 2-3).
 *
 * A recursive-descent parser over the token array from lex.c. Each statement parser reports
 * at most one error; the statement is then skipped up to its ';' and parsing goes on, so one
 * run reports every syntax error of the file (up to the diagnostic limit). Documentation
 * comments are attached at the end: each `::` (or `:[unit]`) comment documents the last name
 * declared before it on its line.
 */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "ast.h"
#include "expr.h"

const char *const ae_op_text[] = {"|", "&", "<", "<=", ">", ">=", "==", "<>", "+", "-",
                                  "*", "/", "^", "-", "+", "!", "%"};
const char *const el_type_names[] = {"C", "L", "G", "R", "E", "J", "S", "T",
                                     "Y", "N", "M", "BI", "BD", "BS", "BT"};
const char *const an_kind_names[] = {"DC",     "TR",    "IC",    "PRINT", "SWEEP",
                                     "FOURIER", "OPT",  "INPUT", "OUTPUT", "AC",
                                     "PZ",     "TRA",   "STEP",  "IMPULSE", "FRE"};

int el_type_lookup(const char *code) {
  for (int i = 0; i < EL__COUNT; i++)
    if (str_ieq(code, el_type_names[i])) return i;
  return -1;
}

int el_type_from_name(const char *name) {
  static const int order[] = {EL_BI, EL_BD, EL_BS, EL_BT, EL_C, EL_L, EL_G, EL_R,
                              EL_E,  EL_J,  EL_S,  EL_T,  EL_Y, EL_N, EL_M};
  for (size_t i = 0; i < sizeof order / sizeof order[0]; i++) {
    const char *code = el_type_names[order[i]];
    if (str_ieqn(name, code, strlen(code))) return order[i];
  }
  return -1;
}

const char *ast_expr_text(const ast_expr *e, arena *a) {
  if (!e->loc.src) return arena_strdup(a, e->name ? e->name : "?");
  const char *s = e->loc.src->text;
  int b = e->beg, en = e->end;
  while (b < en && isspace((unsigned char)s[b])) b++;
  while (en > b && isspace((unsigned char)s[en - 1])) en--;
  return arena_strndup(a, s + b, (size_t)(en - b));
}

/* ---- parser state ---------------------------------------------------------------------------- */

typedef struct decl {
  int line, col;
  ast_doc *doc;
} decl;

typedef struct parser {
  const mp_source *src;
  const token *t;      /* tokens */
  int n, pos;
  arena *a;
  mp_diags *d;
  int failed;          /* the current statement has reported its error */
  int library;
  ast_file *file;
  const lex_result *lx;
  VEC(decl) decls;
} parser;

enum { F_NO_SLASH = 1, F_LIST = 2 };

static const token *tk(parser *P) { return &P->t[P->pos]; }
static const token *tk_at(parser *P, int k) {
  int i = P->pos + k;
  return &P->t[i < P->n ? i : P->n - 1];
}
static int at(parser *P, tok_kind k) { return tk(P)->kind == k; }
static void advance(parser *P) {
  if (P->pos < P->n - 1) P->pos++;
}
static int accept(parser *P, tok_kind k) {
  if (!at(P, k)) return 0;
  advance(P);
  return 1;
}

static mp_loc tloc(parser *P, const token *t) {
  mp_loc l = {P->src, t->line, t->col};
  return l;
}

static int is_ident(parser *P, const token *t, const char *word) {
  (void)P;
  return t->kind == T_IDENT && t->sel == SEL_NONE && str_ieq(t->text, word);
}

/* How a token reads in a message. */
static const char *tdesc(parser *P, const token *t) {
  switch (t->kind) {
    case T_IDENT:
    case T_NUM:
      return arena_printf(P->a, "'%.*s'", t->end - t->beg > 40 ? 40 : t->end - t->beg, P->src->text + t->beg);
    case T_AT: return arena_printf(P->a, "'@%s'", t->text);
    case T_SECTION: return arena_printf(P->a, "the section header '*%s'", t->text);
    default: return tok_kind_name((tok_kind)t->kind);
  }
}

/* Reports one error for the current statement. */
static void perr(parser *P, const token *t, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void perr(parser *P, const token *t, const char *fmt, ...) {
  if (P->failed) return;
  P->failed = 1;
  va_list ap;
  va_start(ap, fmt);
  diag_vadd(P->d, DIAG_ERROR, tloc(P, t), fmt, ap);
  va_end(ap);
}

/* "expected X" at the current token, with the special message for a missing ';'. */
static void expected(parser *P, const char *what) {
  const token *t = tk(P);
  if (t->kind == T_SECTION || t->kind == T_EOF) {
    const token *prev = P->pos > 0 ? &P->t[P->pos - 1] : t;
    mp_loc l = tloc(P, prev);
    l.col += prev->end - prev->beg;
    if (!P->failed) {
      P->failed = 1;
      if (strcmp(what, "';'") == 0 && t->kind == T_SECTION)
        diag_error(P->d, l, "missing ';' at the end of this statement (the line %d starts with '*', which begins %s)",
                   t->line, t->sect == SEC_UNKNOWN ? "a section header, not a continuation" : tdesc(P, t));
      else if (strcmp(what, "';'") == 0)
        diag_error(P->d, l, "missing ';' at the end of this statement (the file ends here)");
      else
        diag_error(P->d, l, "missing ';' (expected %s before %s)", what, tdesc(P, t));
    }
    return;
  }
  perr(P, t, "expected %s, found %s", what, tdesc(P, t));
}

static int expect(parser *P, tok_kind k, const char *what) {
  if (accept(P, k)) return 1;
  expected(P, what);
  return 0;
}

/* After an error: skip to the end of the statement. */
static void sync(parser *P) {
  while (!at(P, T_EOF) && !at(P, T_SECTION) && !at(P, T_EO)) {
    if (accept(P, T_SEMI)) break;
    advance(P);
  }
  P->failed = 0;
}

/* Ends a statement at its ';'. Returns 1 when the statement had no error. */
static int end_stmt(parser *P) {
  if (!P->failed) expect(P, T_SEMI, "';'");
  int ok = !P->failed;
  if (!ok) sync(P);
  return ok;
}

static void add_decl(parser *P, const token *t, ast_doc *doc) {
  decl dc = {t->line, t->col, doc};
  vec_push(P->decls, dc);
}

#define NEW(P, T) ((T *)arena_alloc((P)->a, sizeof(T)))
#define NEWN(P, T, n) ((T *)arena_alloc((P)->a, sizeof(T) * (size_t)((n) > 0 ? (n) : 1)))

/* ---- expressions (language.md 5.1) ------------------------------------------------------------ */

static ast_expr *parse_expr_f(parser *P, int flags);

static ast_expr *mk(parser *P, ae_kind k, const token *first) {
  ast_expr *e = NEW(P, ast_expr);
  e->kind = (uint8_t)k;
  e->loc = tloc(P, first);
  e->beg = first->beg;
  e->end = first->end;
  return e;
}

static ast_expr *mk_unary(parser *P, ae_op op, const token *optok, ast_expr *a) {
  ast_expr *e = mk(P, AE_UNARY, optok);
  e->op = (uint8_t)op;
  e->nargs = 1;
  e->args = NEWN(P, ast_expr *, 1);
  e->args[0] = a;
  e->end = a->end;
  return e;
}

static ast_expr *mk_binary(parser *P, ae_op op, ast_expr *a, ast_expr *b, const token *optok) {
  ast_expr *e = mk(P, AE_BINARY, optok);
  e->op = (uint8_t)op;
  e->nargs = 2;
  e->args = NEWN(P, ast_expr *, 2);
  e->args[0] = a;
  e->args[1] = b;
  e->beg = a->beg;
  e->loc = a->loc;
  e->end = b->end;
  return e;
}

static int digits_only(parser *P, const token *t) {
  for (int i = t->beg; i < t->end; i++)
    if (!isdigit((unsigned char)P->src->text[i])) return 0;
  return 1;
}

static ast_expr *parse_primary(parser *P, int flags) {
  const token *t = tk(P);
  if (t->kind == T_NUM) {
    advance(P);
    ast_expr *e = mk(P, AE_NUM, t);
    e->num = t->num;
    e->digits = (uint8_t)digits_only(P, t);
    return e;
  }
  if (t->kind == T_IDENT) {
    advance(P);
    const token *nx = tk(P);
    int call = nx->kind == T_LPAREN && !((flags & F_LIST) && nx->space_before);
    if (call && t->sel == SEL_NONE) {
      advance(P);
      ast_expr *e = mk(P, AE_CALL, t);
      e->name = t->text;
      VEC(ast_expr *) args = {0};
      if (!at(P, T_RPAREN)) {
        do {
          ast_expr *a = parse_expr_f(P, 0);
          if (!a) {
            vec_free(args);
            return NULL;
          }
          vec_push(args, a);
        } while (accept(P, T_COMMA));
      }
      const token *close = tk(P);
      if (!expect(P, T_RPAREN, "',' or ')' in the argument list")) {
        vec_free(args);
        return NULL;
      }
      e->nargs = args.n;
      e->args = NEWN(P, ast_expr *, args.n);
      if (args.n) memcpy(e->args, args.v, sizeof(ast_expr *) * (size_t)args.n);
      vec_free(args);
      e->end = close->end;
      return e;
    }
    ast_expr *e = mk(P, AE_NAME, t);
    e->name = t->text;
    e->sel = t->sel;
    return e;
  }
  if (t->kind == T_LPAREN) {
    advance(P);
    ast_expr *e = parse_expr_f(P, 0);
    if (!e) return NULL;
    const token *close = tk(P);
    if (!expect(P, T_RPAREN, "')'")) return NULL;
    /* keep the parentheses in the text span */
    e->beg = t->beg;
    e->end = close->end;
    return e;
  }
  expected(P, "an expression");
  return NULL;
}

static ast_expr *parse_unary(parser *P, int flags);

static ast_expr *parse_power(parser *P, int flags) {
  ast_expr *a = parse_primary(P, flags);
  if (!a) return NULL;
  if (at(P, T_CARET)) {
    const token *op = tk(P);
    advance(P);
    ast_expr *b = parse_unary(P, flags); /* right-associative; 2^-1 allowed */
    if (!b) return NULL;
    return mk_binary(P, OP_POW, a, b, op);
  }
  return a;
}

static ast_expr *parse_unary(parser *P, int flags) {
  const token *t = tk(P);
  ae_op op;
  switch (t->kind) {
    case T_MINUS: op = OP_NEG; break;
    case T_PLUS: op = OP_PLUS; break;
    case T_BANG: op = OP_NOT; break;
    case T_PERCENT: op = OP_DDT; break;
    default: return parse_power(P, flags);
  }
  advance(P);
  ast_expr *a = parse_unary(P, flags);
  if (!a) return NULL;
  return mk_unary(P, op, t, a);
}

static ast_expr *parse_mul(parser *P, int flags) {
  ast_expr *a = parse_unary(P, flags);
  while (a && (at(P, T_STAR) || (at(P, T_SLASH) && !(flags & F_NO_SLASH)))) {
    const token *op = tk(P);
    advance(P);
    ast_expr *b = parse_unary(P, flags);
    if (!b) return NULL;
    a = mk_binary(P, op->kind == T_STAR ? OP_MUL : OP_DIV, a, b, op);
  }
  return a;
}

static ast_expr *parse_add(parser *P, int flags) {
  ast_expr *a = parse_mul(P, flags);
  while (a && (at(P, T_PLUS) || at(P, T_MINUS))) {
    const token *op = tk(P);
    advance(P);
    ast_expr *b = parse_mul(P, flags);
    if (!b) return NULL;
    a = mk_binary(P, op->kind == T_PLUS ? OP_ADD : OP_SUB, a, b, op);
  }
  return a;
}

static int cmp_op(tok_kind k) {
  switch (k) {
    case T_LT: return OP_LT;
    case T_LE: return OP_LE;
    case T_GT: return OP_GT;
    case T_GE: return OP_GE;
    case T_EQ: return OP_EQ;
    case T_NE: return OP_NE;
    default: return -1;
  }
}

static ast_expr *parse_cmp(parser *P, int flags) {
  ast_expr *a = parse_add(P, flags);
  if (!a) return NULL;
  int op = cmp_op((tok_kind)tk(P)->kind);
  if (op < 0) return a;
  const token *optok = tk(P);
  advance(P);
  ast_expr *b = parse_add(P, flags);
  if (!b) return NULL;
  if (cmp_op((tok_kind)tk(P)->kind) >= 0) {
    perr(P, tk(P), "comparisons do not chain: write 'a < b & b < c' instead of 'a < b < c'");
    return NULL;
  }
  return mk_binary(P, (ae_op)op, a, b, optok);
}

static ast_expr *parse_and(parser *P, int flags) {
  ast_expr *a = parse_cmp(P, flags);
  while (a && at(P, T_AMP)) {
    const token *op = tk(P);
    advance(P);
    ast_expr *b = parse_cmp(P, flags);
    if (!b) return NULL;
    a = mk_binary(P, OP_AND, a, b, op);
  }
  return a;
}

static ast_expr *parse_expr_f(parser *P, int flags) {
  ast_expr *a = parse_and(P, flags);
  while (a && at(P, T_BAR)) {
    const token *op = tk(P);
    advance(P);
    ast_expr *b = parse_and(P, flags);
    if (!b) return NULL;
    a = mk_binary(P, OP_OR, a, b, op);
  }
  return a;
}

static ast_expr *parse_expr(parser *P) { return parse_expr_f(P, 0); }

/* Can this token start an expression (used for white-space separated number lists)? */
static int starts_expr(const token *t) {
  return t->kind == T_NUM || t->kind == T_IDENT || t->kind == T_LPAREN || t->kind == T_BANG ||
         t->kind == T_PERCENT;
}

/* `e {[,] e}`: min..max expressions separated by commas or white space. */
static int parse_list(parser *P, int min, int max, ast_expr ***out, const char *what) {
  VEC(ast_expr *) v = {0};
  for (;;) {
    ast_expr *e = parse_expr_f(P, F_LIST);
    if (!e) break;
    vec_push(v, e);
    if (accept(P, T_COMMA)) continue;
    if (starts_expr(tk(P)) && !is_ident(P, tk(P), "LIN")) continue;
    break;
  }
  int n = v.n;
  if (!P->failed && (n < min || n > max)) {
    if (min == max)
      perr(P, tk(P), "%s takes %d value%s, found %d", what, min, min == 1 ? "" : "s", n);
    else
      perr(P, tk(P), "%s takes %d to %d values, found %d", what, min, max, n);
  }
  *out = NEWN(P, ast_expr *, n);
  if (n) memcpy(*out, v.v, sizeof(ast_expr *) * (size_t)n);
  vec_free(v);
  return P->failed ? -1 : n;
}

/* ---- system statements (language.md 3) -------------------------------------------------------- */

static int is_node_token(parser *P, const token *t) {
  return (t->kind == T_IDENT && t->sel == SEL_NONE) || (t->kind == T_NUM && digits_only(P, t));
}

static int parse_node(parser *P, ast_name *out) {
  const token *t = tk(P);
  if (!is_node_token(P, t)) {
    if (t->kind == T_NUM)
      perr(P, t, "a node name is an identifier or a digit string, found %s", tdesc(P, t));
    else
      expected(P, "a node name");
    return 0;
  }
  if (t->kind == T_NUM && t->end - t->beg > 1 && P->src->text[t->beg] == '0') {
    perr(P, t, "a digit-string node name has no leading zeros ('%.*s')", t->end - t->beg, P->src->text + t->beg);
    return 0;
  }
  out->name = t->kind == T_NUM ? arena_strndup(P->a, P->src->text + t->beg, (size_t)(t->end - t->beg)) : t->text;
  out->loc = tloc(P, t);
  advance(P);
  return 1;
}

/* poles: node [- node] {, node [- node]} */
static int parse_poles(parser *P, ast_stmt *s) {
  for (;;) {
    if (s->npoles == 2) {
      perr(P, tk(P), "an element has at most two pole pairs ('a-b, c-d')");
      return 0;
    }
    ast_pole *p = &s->poles[s->npoles++];
    if (!parse_node(P, &p->a)) return 0;
    if (accept(P, T_MINUS) && !parse_node(P, &p->b)) return 0;
    if (!accept(P, T_COMMA)) return 1;
  }
}

static ast_expr **copy_exprs(parser *P, ast_expr **v, int n) {
  ast_expr **d = NEWN(P, ast_expr *, n);
  if (n) memcpy(d, v, sizeof(ast_expr *) * (size_t)n);
  return d;
}

/* ( e {, e} ) */
static int parse_coeffs(parser *P, ast_expr ***out, int *n) {
  if (!expect(P, T_LPAREN, "'(' starting the coefficient list of a BT block")) return 0;
  VEC(ast_expr *) v = {0};
  do {
    ast_expr *e = parse_expr(P);
    if (!e) {
      vec_free(v);
      return 0;
    }
    vec_push(v, e);
  } while (accept(P, T_COMMA));
  *out = copy_exprs(P, v.v, v.n);
  *n = v.n;
  vec_free(v);
  return expect(P, T_RPAREN, "',' or ')' in the coefficient list");
}

/* The part after the poles: `= value` (BT: `= u / (b...) / (a...)`, N: nothing). */
static void parse_elem_value(parser *P, ast_stmt *s) {
  if (s->el_type == EL_N) {
    if (at(P, T_ASSIGN)) perr(P, tk(P), "a nullor (N) is written without '= value'");
    return;
  }
  if (!expect(P, T_ASSIGN, s->npoles ? "'=' or more poles ('-' or ',')" : "'='")) return;
  if (s->el_type == EL_BT) {
    s->value = parse_expr_f(P, F_NO_SLASH);
    if (!s->value) return;
    if (!expect(P, T_SLASH, "'/' before the numerator coefficients of a BT block")) return;
    if (!parse_coeffs(P, &s->num, &s->nnum)) return;
    if (!expect(P, T_SLASH, "'/' before the denominator coefficients of a BT block")) return;
    parse_coeffs(P, &s->den, &s->nden);
    return;
  }
  s->value = parse_expr(P);
}

static ast_stmt *new_stmt(parser *P, st_kind k, const token *first) {
  ast_stmt *s = NEW(P, ast_stmt);
  s->kind = (uint8_t)k;
  s->loc = tloc(P, first);
  return s;
}

static void set_name(parser *P, ast_name *n, const token *t) {
  n->name = t->text;
  n->loc = tloc(P, t);
}

static ast_stmt *parse_element(parser *P, const token *name, int type, int explicit_type) {
  ast_stmt *s = new_stmt(P, ST_ELEM, name);
  set_name(P, &s->name, name);
  s->el_type = (uint8_t)type;
  s->explicit_type = (uint8_t)explicit_type;
  /* a block's doc documents its output signal, any other's the element */
  if (!parse_poles(P, s)) return s;
  add_decl(P, type >= EL_BI ? &P->t[P->pos - 1] : name, &s->doc);
  parse_elem_value(P, s);
  return s;
}

static ast_stmt *parse_call(parser *P, const token *name) {
  ast_stmt *s = new_stmt(P, ST_CALL, name);
  set_name(P, &s->name, name);
  const token *at_tok = tk(P);
  advance(P); /* @SUB */
  s->sub.name = at_tok->text;
  s->sub.loc = tloc(P, at_tok);
  VEC(ast_expr *) acts = {0};
  if (!at(P, T_SEMI) && !at(P, T_SLASH)) {
    do {
      ast_expr *e = parse_expr_f(P, F_NO_SLASH);
      if (!e) break;
      vec_push(acts, e);
    } while (accept(P, T_COMMA));
  }
  s->nactuals = acts.n;
  s->actuals = copy_exprs(P, acts.v, acts.n);
  s->actual_docs = NEWN(P, ast_doc, acts.n);
  for (int i = 0; i < acts.n; i++)
    if (acts.v[i]->kind == AE_NAME) {
      token fake = {0};
      fake.line = acts.v[i]->loc.line;
      fake.col = acts.v[i]->loc.col;
      add_decl(P, &fake, &s->actual_docs[i]);
    }
  vec_free(acts);
  if (P->failed) return s;
  if (accept(P, T_SLASH)) {
    VEC(ast_keyval) ps = {0};
    int seen_named = 0;
    do {
      ast_keyval kv = {0};
      const token *t = tk(P);
      kv.loc = tloc(P, t);
      if (t->kind == T_IDENT && t->sel == SEL_NONE && tk_at(P, 1)->kind == T_ASSIGN) {
        kv.key = t->text;
        advance(P);
        advance(P);
        seen_named = 1;
      } else if (seen_named) {
        perr(P, t, "positional parameters come before named ones");
        break;
      }
      kv.value = parse_expr(P);
      if (!kv.value) break;
      vec_push(ps, kv);
    } while (accept(P, T_COMMA));
    s->nparams = ps.n;
    s->params = NEWN(P, ast_keyval, ps.n);
    if (ps.n) memcpy(s->params, ps.v, sizeof(ast_keyval) * (size_t)ps.n);
    vec_free(ps);
  }
  return s;
}

static ast_stmt *parse_ufunc(parser *P, const token *name) {
  ast_stmt *s = new_stmt(P, ST_UFUNC, name);
  set_name(P, &s->name, name);
  add_decl(P, name, &s->doc);
  advance(P); /* / */
  const token *kind = tk(P);
  s->uf_kind = (uint8_t)(str_ieq(kind->text, "TAB") ? UF_TAB : str_ieq(kind->text, "LIN") ? UF_LIN : UF_POL);
  advance(P);
  advance(P); /* / */
  VEC(ast_keyval) v = {0};
  if (s->uf_kind == UF_TAB && is_ident(P, tk(P), "FILE") && tk_at(P, 1)->kind == T_STRING) {
    advance(P);
    s->file = tk(P)->text;
    s->file_loc = tloc(P, tk(P));
    advance(P);
    return s;
  }
  do {
    ast_keyval kv = {0};
    const token *t = tk(P);
    kv.loc = tloc(P, t);
    if (s->uf_kind == UF_LIN) {
      if (t->kind != T_IDENT || t->sel != SEL_NONE || tk_at(P, 1)->kind != T_ASSIGN) {
        expected(P, "a key of a /LIN/ function (A=, B=, L=, U=, SL=, SU=)");
        break;
      }
      kv.key = t->text;
      advance(P);
      advance(P);
    }
    kv.value = parse_expr(P);
    if (!kv.value) break;
    vec_push(v, kv);
  } while (accept(P, T_COMMA));
  s->ndata = v.n;
  s->data = NEWN(P, ast_keyval, v.n);
  if (v.n) memcpy(s->data, v.v, sizeof(ast_keyval) * (size_t)v.n);
  vec_free(v);
  return s;
}

static ast_stmt *parse_sysvar(parser *P) {
  const token *first = tk(P);
  ast_stmt *s = new_stmt(P, ST_SYSVAR, first);
  advance(P);
  VEC(ast_name) v = {0};
  do {
    const token *t = tk(P);
    if (t->kind != T_IDENT || t->sel != SEL_NONE || strchr(t->text, '.')) {
      expected(P, "the name of an unknown declared by SYSVAR");
      break;
    }
    ast_name n;
    set_name(P, &n, t);
    vec_push(v, n);
    add_decl(P, t, NEW(P, ast_doc));
    advance(P);
  } while (accept(P, T_COMMA));
  s->nnames = v.n;
  s->names = NEWN(P, ast_name, v.n);
  if (v.n) memcpy(s->names, v.v, sizeof(ast_name) * (size_t)v.n);
  vec_free(v);
  return s;
}

static int is_plain_name(const token *t) { return t->kind == T_IDENT && t->sel == SEL_NONE && !strchr(t->text, '.'); }

/* One system statement, classified as language.md 3.0 says. NULL after an error. */
static ast_stmt *parse_system_stmt(parser *P) {
  const token *t = tk(P), *t1 = tk_at(P, 1);
  ast_stmt *s = NULL;
  if (is_ident(P, t, "SYSVAR") && t1->kind == T_IDENT) {
    s = parse_sysvar(P);
  } else if (is_plain_name(t) && t1->kind == T_GT) {
    advance(P);
    advance(P);
    const token *ty = tk(P);
    if (ty->kind == T_AT) {
      s = parse_call(P, t);
    } else if (ty->kind == T_IDENT && ty->sel == SEL_NONE) {
      int type = el_type_lookup(ty->text);
      if (type < 0) {
        perr(P, ty, "unknown element type '%s' (types: C L G R E J S T Y N M BI BD BS BT, or @SUBMODEL)", ty->text);
      } else {
        advance(P);
        s = parse_element(P, t, type, 1);
      }
    } else {
      expected(P, "an element type or '@SUBMODEL' after '>'");
    }
  } else if (is_plain_name(t) && t1->kind == T_SLASH && tk_at(P, 2)->kind == T_IDENT &&
             tk_at(P, 3)->kind == T_SLASH &&
             (is_ident(P, tk_at(P, 2), "TAB") || is_ident(P, tk_at(P, 2), "LIN") || is_ident(P, tk_at(P, 2), "POL"))) {
    advance(P);
    s = parse_ufunc(P, t);
  } else if (is_plain_name(t) && is_node_token(P, t1)) {
    int type = el_type_from_name(t->text);
    if (type < 0) {
      int n = 0;
      while (isalpha((unsigned char)t->text[n]) && n < 2) n++;
      perr(P, t,
           "unknown element type '%.*s' in '%s' (an element named without '> TYPE' must start with "
           "one of C L G R E J S T Y N M BI BD BS BT)",
           n ? n : 1, t->text, t->text);
    } else {
      advance(P);
      s = parse_element(P, t, type, 0);
    }
  } else if (is_plain_name(t) && t1->kind == T_ASSIGN) {
    s = new_stmt(P, ST_DEF, t);
    set_name(P, &s->name, t);
    add_decl(P, t, &s->doc);
    advance(P);
    advance(P);
    s->value = parse_expr(P);
  } else if (t->kind == T_AT) {
    perr(P, t, "a submodel call needs an instance name: 'name > @%s ...;'", t->text);
  } else {
    s = new_stmt(P, ST_EQ, t);
    s->lhs = parse_expr(P);
    if (s->lhs) {
      if (at(P, T_ASSIGN)) {
        advance(P);
        s->value = parse_expr(P);
      } else {
        expected(P, "'=' (a statement that is not a definition, element or call is an equation 'lhs = rhs')");
      }
    }
  }
  return end_stmt(P) ? s : NULL;
}

/* ---- submodel definitions (language.md 4.2) -------------------------------------------------- */

static void parse_submodel(parser *P) {
  const token *t = tk(P);
  if (!is_plain_name(t)) {
    if (t->kind == T_EO)
      perr(P, t, "'EO@' without a submodel definition before it");
    else
      expected(P, P->library ? "a submodel definition 'NAME terminals / parameters;'"
                             : "a submodel definition or '*SYSTEM;'");
    sync(P);
    return;
  }
  ast_submodel *m = NEW(P, ast_submodel);
  set_name(P, &m->name, t);
  for (int i = 0; i < P->lx->docs.n; i++) {
    const doc_comment *dc = &P->lx->docs.v[i];
    if (dc->is_double && dc->whole_line && dc->line == t->line - 1) {
      m->doc.unit = dc->unit;
      m->doc.text = dc->text;
    }
  }
  advance(P);
  VEC(ast_name) terms = {0};
  VEC(ast_param) params = {0};
  if (is_plain_name(tk(P))) {
    do {
      if (!is_plain_name(tk(P))) {
        expected(P, "a terminal name");
        break;
      }
      ast_name n;
      set_name(P, &n, tk(P));
      vec_push(terms, n);
      advance(P);
    } while (accept(P, T_COMMA));
  }
  if (!P->failed && accept(P, T_SLASH)) {
    do {
      if (!is_plain_name(tk(P))) {
        expected(P, "a parameter name");
        break;
      }
      ast_param p = {0};
      set_name(P, &p.name, tk(P));
      advance(P);
      if (accept(P, T_ASSIGN)) {
        p.dflt = parse_expr(P);
        if (!p.dflt) break;
      }
      vec_push(params, p);
    } while (accept(P, T_COMMA));
  }
  m->nterms = terms.n;
  m->terms = NEWN(P, ast_name, terms.n);
  m->term_docs = NEWN(P, ast_doc, terms.n);
  if (terms.n) memcpy(m->terms, terms.v, sizeof(ast_name) * (size_t)terms.n);
  m->nparams = params.n;
  m->params = NEWN(P, ast_param, params.n);
  if (params.n) memcpy(m->params, params.v, sizeof(ast_param) * (size_t)params.n);
  for (int i = 0; i < m->nterms; i++) {
    decl dc = {m->terms[i].loc.line, m->terms[i].loc.col, &m->term_docs[i]};
    vec_push(P->decls, dc);
  }
  for (int i = 0; i < m->nparams; i++) {
    decl dc = {m->params[i].name.loc.line, m->params[i].name.loc.col, &m->params[i].doc};
    vec_push(P->decls, dc);
  }
  vec_free(terms);
  vec_free(params);
  if (!P->failed && !at(P, T_SEMI)) expected(P, m->nparams ? "',' or ';'" : "',', '/' or ';' ending the submodel header");
  end_stmt(P);
  while (!at(P, T_EO) && !at(P, T_EOF) && !at(P, T_SECTION) && !diag_full(P->d)) {
    ast_stmt *s = parse_system_stmt(P);
    if (s) vec_push(m->body, s);
  }
  if (at(P, T_EO)) {
    m->end_loc = tloc(P, tk(P));
    advance(P);
    if (!accept(P, T_SEMI)) {
      expected(P, "';' after 'EO@'");
      P->failed = 0;
    }
  } else {
    diag_error(P->d, m->name.loc, "the definition of submodel '%s' has no 'EO@;' ending it", m->name.name);
  }
  vec_push(P->file->submodels, m);
}

/* ---- analysis statements (analyses.md 2, 3) ---------------------------------------------------- */

static const char *section_stmts(int sect) {
  switch (sect) {
    case SEC_TR: return "DC, TR, IC, PRINT, SWEEP, FOURIER, OPT";
    case SEC_AC: return "INPUT, OUTPUT, AC, SWEEP";
    case SEC_PZ: return "INPUT, OUTPUT, PZ";
    case SEC_TRA: return "INPUT, OUTPUT, TRA, STEP, IMPULSE";
    case SEC_FRE: return "INPUT, OUTPUT, FRE";
    default: return "";
  }
}

static int allowed(int sect, int kind) {
  switch (sect) {
    case SEC_TR: return kind == AN_DC || kind == AN_TR || kind == AN_IC || kind == AN_PRINT || kind == AN_SWEEP ||
                        kind == AN_FOURIER || kind == AN_OPT;
    case SEC_AC: return kind == AN_INPUT || kind == AN_OUTPUT || kind == AN_AC || kind == AN_SWEEP;
    case SEC_PZ: return kind == AN_INPUT || kind == AN_OUTPUT || kind == AN_PZ;
    case SEC_TRA: return kind == AN_INPUT || kind == AN_OUTPUT || kind == AN_TRA || kind == AN_STEP || kind == AN_IMPULSE;
    case SEC_FRE: return kind == AN_INPUT || kind == AN_OUTPUT || kind == AN_FRE;
    default: return 0;
  }
}

/* item {, item}, with the docs written after items on their lines */
static void parse_items(parser *P, ast_astmt *s, const char *what) {
  VEC(ast_expr *) v = {0};
  do {
    if (at(P, T_SEMI) || at(P, T_SECTION) || at(P, T_EOF)) {
      expected(P, what);
      break;
    }
    ast_expr *e = parse_expr(P);
    if (!e) break;
    vec_push(v, e);
  } while (accept(P, T_COMMA));
  s->nitems = v.n;
  s->items = copy_exprs(P, v.v, v.n);
  s->item_docs = NEWN(P, ast_doc, v.n);
  for (int i = 0; i < v.n; i++) {
    decl dc = {v.v[i]->loc.line, v.v[i]->loc.col, &s->item_docs[i]};
    vec_push(P->decls, dc);
  }
  vec_free(v);
}

static int parse_name_into(parser *P, ast_name *n, const char *what) {
  if (!is_plain_name(tk(P))) {
    expected(P, what);
    return 0;
  }
  set_name(P, n, tk(P));
  advance(P);
  return 1;
}

/* name = e, e [, e]  (DC sweep), and  name = v {, v} [LIN]  (SWEEP) */
static void parse_sweep_spec(parser *P, ast_astmt *s) {
  if (!parse_name_into(P, &s->name, "the name of the parameter to sweep")) return;
  if (!expect(P, T_ASSIGN, "'='")) return;
  VEC(ast_expr *) v = {0};
  do {
    ast_expr *e = parse_expr(P);
    if (!e) break;
    vec_push(v, e);
  } while (accept(P, T_COMMA));
  if (!P->failed && s->kind == AN_SWEEP && is_ident(P, tk(P), "LIN")) {
    advance(P);
    s->lin = 1;
  }
  s->nexprs = v.n;
  s->exprs = copy_exprs(P, v.v, v.n);
  vec_free(v);
  if (P->failed) return;
  if (s->kind == AN_DC && (s->nexprs < 2 || s->nexprs > 3))
    perr(P, tk(P), "a DC sweep is 'DC p = from, to [, intervals];' (found %d values)", s->nexprs);
  if (s->kind == AN_SWEEP && s->lin && s->nexprs != 3)
    perr(P, tk(P), "a SWEEP range is 'SWEEP p = from, to, count LIN;' (found %d values)", s->nexprs);
}

static void parse_assignments(parser *P, ast_astmt *s, int ic) {
  VEC(ast_expr *) targets = {0};
  VEC(ast_expr *) vals = {0};
  VEC(ast_name) keys = {0};
  do {
    const token *t = tk(P);
    if (t->kind != T_IDENT) {
      expected(P, ic ? "the name of a state to set" : "an option name (rtol, atol, hmax, hmin, h0, maxord, maxsteps)");
      break;
    }
    if (ic) {
      ast_expr *e = mk(P, AE_NAME, t);
      e->name = t->text;
      e->sel = t->sel;
      vec_push(targets, e);
    } else {
      ast_name n;
      set_name(P, &n, t);
      vec_push(keys, n);
    }
    advance(P);
    if (!expect(P, T_ASSIGN, "'='")) break;
    ast_expr *e = parse_expr(P);
    if (!e) break;
    vec_push(vals, e);
  } while (accept(P, T_COMMA));
  s->nexprs = vals.n;
  s->exprs = copy_exprs(P, vals.v, vals.n);
  s->nitems = targets.n;
  s->items = copy_exprs(P, targets.v, targets.n);
  s->keys = NEWN(P, ast_name, keys.n);
  if (keys.n) memcpy(s->keys, keys.v, sizeof(ast_name) * (size_t)keys.n);
  vec_free(targets);
  vec_free(vals);
  vec_free(keys);
}

/* Is the '(' at the current position PRINT's count: directly after PRINT, an item after ')'? */
static int print_count_follows(parser *P, const token *kw) {
  const token *t = tk(P);
  if (t->kind != T_LPAREN || t->space_before || t->beg != kw->end) return 0;
  int depth = 0;
  for (int i = P->pos; i < P->n; i++) {
    int k = P->t[i].kind;
    if (k == T_LPAREN) depth++;
    else if (k == T_RPAREN && --depth == 0) {
      int nk = P->t[i + 1 < P->n ? i + 1 : i].kind;
      return nk != T_SEMI && nk != T_EOF && nk != T_SECTION && nk != T_COMMA && nk != T_RPAREN;
    } else if (k == T_SEMI || k == T_EOF || k == T_SECTION)
      return 0;
  }
  return 0;
}

static ast_astmt *parse_analysis_stmt(parser *P, ast_section *sec) {
  const token *kw = tk(P);
  int kind = -1;
  if (kw->kind == T_IDENT && kw->sel == SEL_NONE)
    for (int k = 0; k < AN__COUNT; k++)
      if (str_ieq(kw->text, an_kind_names[k])) kind = k;
  if (kind < 0 || !allowed(sec->kind, kind)) {
    if (kind < 0)
      perr(P, kw, "expected a statement of a *%s section (%s), found %s", sec_names[sec->kind],
           section_stmts(sec->kind), tdesc(P, kw));
    else
      perr(P, kw, "%s is not a statement of a *%s section (it takes %s)", an_kind_names[kind],
           sec_names[sec->kind], section_stmts(sec->kind));
    sync(P);
    return NULL;
  }
  ast_astmt *s = NEW(P, ast_astmt);
  s->kind = (uint8_t)kind;
  s->loc = tloc(P, kw);
  advance(P);
  switch (kind) {
    case AN_DC:
      if (!at(P, T_SEMI)) parse_sweep_spec(P, s);
      break;
    case AN_TR: parse_list(P, 2, 2, &s->exprs, "TR") >= 0 ? (void)(s->nexprs = 2) : (void)0; break;
    case AN_TRA: {
      int n = parse_list(P, 2, 3, &s->exprs, "TRA");
      if (n > 0) s->nexprs = n;
      break;
    }
    case AN_AC:
    case AN_FRE: {
      if (is_ident(P, tk(P), "LIN") && starts_expr(tk_at(P, 1))) {
        s->lin = 1;
        advance(P);
      }
      int n = parse_list(P, 2, 3, &s->exprs, an_kind_names[kind]);
      if (n > 0) s->nexprs = n;
      if (s->lin && n == 2) perr(P, tk(P), "%s LIN needs the number of points: '%s LIN f1 f2 n;'",
                                 an_kind_names[kind], an_kind_names[kind]);
      break;
    }
    case AN_IC: parse_assignments(P, s, 1); break;
    case AN_OPT: parse_assignments(P, s, 0); break;
    case AN_PRINT:
      if (print_count_follows(P, kw)) {
        advance(P);
        s->count = parse_expr(P);
        if (!s->count || !expect(P, T_RPAREN, "')' after the PRINT count")) break;
      }
      parse_items(P, s, "an item to print");
      break;
    case AN_SWEEP: parse_sweep_spec(P, s); break;
    case AN_FOURIER: {
      if (!expect(P, T_LPAREN, "'(' starting 'FOURIER (period, harmonics)'")) break;
      ast_expr *T = parse_expr(P);
      if (!T || !expect(P, T_COMMA, "',' between the period and the number of harmonics")) break;
      ast_expr *nh = parse_expr(P);
      if (!nh || !expect(P, T_RPAREN, "')'")) break;
      s->nexprs = 2;
      s->exprs = NEWN(P, ast_expr *, 2);
      s->exprs[0] = T;
      s->exprs[1] = nh;
      parse_items(P, s, "an item to analyse");
      break;
    }
    case AN_INPUT: parse_name_into(P, &s->name, "the name of the source that drives the analysis"); break;
    case AN_OUTPUT: parse_items(P, s, "an output item"); break;
    default: break; /* PZ, STEP, IMPULSE: nothing more */
  }
  return end_stmt(P) ? s : NULL;
}

/* ---- the file ----------------------------------------------------------------------------------- */

static int decl_cmp(const void *x, const void *y) {
  const decl *a = x, *b = y;
  if (a->line != b->line) return a->line < b->line ? -1 : 1;
  return (a->col > b->col) - (a->col < b->col);
}

/* Each doc comment documents the declaration on its line with the largest column before it. */
static void attach_docs(parser *P) {
  if (P->decls.n > 1) qsort(P->decls.v, (size_t)P->decls.n, sizeof(decl), decl_cmp);
  for (int i = 0; i < P->lx->docs.n; i++) {
    const doc_comment *dc = &P->lx->docs.v[i];
    int lo = 0, hi = P->decls.n; /* first decl at or after (line, col) */
    while (lo < hi) {
      int mid = (lo + hi) / 2;
      const decl *c = &P->decls.v[mid];
      if (c->line < dc->line || (c->line == dc->line && c->col < dc->col)) lo = mid + 1;
      else hi = mid;
    }
    if (lo == 0 || P->decls.v[lo - 1].line != dc->line) continue;
    ast_doc *doc = P->decls.v[lo - 1].doc;
    if (dc->unit && !doc->unit) doc->unit = dc->unit;
    if (dc->text && *dc->text && !doc->text) doc->text = dc->text;
  }
}

static void parse_file(parser *P) {
  ast_file *f = P->file;
  ast_section *sec = NULL;
  int in_system = 0;
  if (!P->library) {
    int has = 0;
    for (int i = 0; i < P->n && !has; i++) has = P->t[i].kind == T_SECTION && P->t[i].sect == SEC_SYSTEM;
    if (!has) {
      /* read the statements as the system's, to report their own errors too */
      diag_error(P->d, tloc(P, tk(P)), "the file has no '*SYSTEM;' section: write '*SYSTEM;' before the model's statements");
      in_system = 1;
      f->has_system = 1;
    }
  }
  while (!at(P, T_EOF) && !diag_full(P->d)) {
    const token *t = tk(P);
    if (t->kind == T_SECTION) {
      advance(P);
      if (t->sect == SEC_END) break;
      if (t->sect == SEC_UNKNOWN) {
        diag_error(P->d, tloc(P, t), "unknown section '*%s' (sections are *SYSTEM, *TR, *AC, *PZ, *TRA, *FRE, *END)",
                   t->text);
        while (!at(P, T_SECTION) && !at(P, T_EOF)) advance(P);
        continue;
      }
      if (t->sect == SEC_SYSTEM) {
        if (P->library) {
          diag_error(P->d, tloc(P, t), "a library file holds submodel definitions only; '*SYSTEM;' is not allowed here");
        } else if (f->has_system) {
          diag_error(P->d, tloc(P, t), "a second '*SYSTEM;' section (a file has exactly one)");
        }
        f->has_system = 1;
        f->system_loc = tloc(P, t);
        in_system = 1;
        sec = NULL;
        continue;
      }
      if (!f->has_system && !P->library)
        diag_error(P->d, tloc(P, t), "the analysis section '*%s' comes before '*SYSTEM;'", sec_names[t->sect]);
      if (P->library) diag_error(P->d, tloc(P, t), "a library file holds submodel definitions only");
      sec = NEW(P, ast_section);
      sec->kind = t->sect;
      sec->index = f->sections.n + 1;
      sec->loc = tloc(P, t);
      vec_push(f->sections, sec);
      in_system = 0;
      continue;
    }
    if (sec) {
      ast_astmt *s = parse_analysis_stmt(P, sec);
      if (s) vec_push(sec->stmts, s);
    } else if (in_system) {
      ast_stmt *s = parse_system_stmt(P);
      if (s) vec_push(f->system, s);
    } else {
      parse_submodel(P);
    }
  }
  attach_docs(P);
}

static void parser_init(parser *P, const mp_source *src, const lex_result *lx, arena *a, mp_diags *d) {
  memset(P, 0, sizeof *P);
  P->src = src;
  P->t = lx->toks.v;
  P->n = lx->toks.n;
  P->a = a;
  P->d = d;
  P->lx = lx;
}

/* The tree's lists grew with malloc; move them into the arena so the tree has one owner. */
#define VEC_TO_ARENA(P, vec)                                              \
  do {                                                                    \
    size_t bytes_ = sizeof(*(vec).v) * (size_t)(vec).n;                   \
    void *p_ = arena_alloc((P)->a, bytes_ ? bytes_ : 1);                  \
    if (bytes_) memcpy(p_, (vec).v, bytes_);                              \
    free((vec).v);                                                        \
    (vec).v = p_;                                                         \
    (vec).cap = (vec).n;                                                  \
  } while (0)

static void tree_to_arena(parser *P) {
  ast_file *f = P->file;
  for (int i = 0; i < f->submodels.n; i++) VEC_TO_ARENA(P, f->submodels.v[i]->body);
  for (int i = 0; i < f->sections.n; i++) VEC_TO_ARENA(P, f->sections.v[i]->stmts);
  VEC_TO_ARENA(P, f->submodels);
  VEC_TO_ARENA(P, f->sections);
  VEC_TO_ARENA(P, f->system);
}

ast_file *parse_source(const mp_source *src, int library, arena *a, mp_diags *d) {
  lex_result lx;
  lex_source(src, a, d, &lx);
  parser P;
  parser_init(&P, src, &lx, a, d);
  P.library = library;
  P.file = NEW(&P, ast_file);
  P.file->src = src;
  P.file->title = lx.title;
  parse_file(&P);
  tree_to_arena(&P);
  vec_free(P.decls);
  lex_result_free(&lx);
  return P.file;
}

ast_expr *parse_expr_source(const mp_source *src, arena *a, mp_diags *d) {
  lex_result lx;
  int before = d->nerrors;
  lex_source(src, a, d, &lx);
  parser P;
  parser_init(&P, src, &lx, a, d);
  ast_expr *e = d->nerrors == before ? parse_expr(&P) : NULL;
  if (e && !at(&P, T_EOF)) {
    expected(&P, "the end of the value");
    e = NULL;
  }
  vec_free(P.decls);
  lex_result_free(&lx);
  return e;
}
