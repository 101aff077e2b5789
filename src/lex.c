/* lex.c — characters to tokens (language.md section 1).
 *
 * One pass over the whole source. The lexer knows about lines only where the language does:
 * a `*` that is the first non-blank character of a line starts a title (`*:`) or a section
 * header (`*NAME;`), `:` starts a comment that runs to the end of the line, and `*END;` ends
 * the file.
 */
#include "lex.h"

#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

const char *const sel_names[] = {"", "V", "I", "VD", "ID", "V2", "I2", "VD2", "ID2"};
const char *const sec_names[] = {"SYSTEM", "TR", "AC", "PZ", "TRA", "FRE", "END", "?"};

typedef struct lexer {
  const mp_source *src;
  const char *s;     /* text */
  int len, pos;
  int line, line_pos; /* current line number and offset of its first character */
  int line_blank;     /* only white space so far on this line */
  int space;          /* white space or comment since the last token */
  arena *a;
  mp_diags *d;
  lex_result *out;
} lexer;

static mp_loc loc_at(const lexer *L, int pos) {
  mp_loc l = {L->src, L->line, pos - L->line_pos + 1};
  return l;
}

static int peekc(const lexer *L, int k) { return L->pos + k < L->len ? (unsigned char)L->s[L->pos + k] : 0; }
static int is_ident_start(int c) { return isalpha(c) || c == '_'; }
static int is_ident_char(int c) { return isalnum(c) || c == '_'; }

static token *push_tok(lexer *L, tok_kind k, int beg) {
  token t = {0};
  t.kind = (uint8_t)k;
  t.line = L->line;
  t.col = beg - L->line_pos + 1;
  t.beg = beg;
  t.end = L->pos;
  t.space_before = (uint8_t)L->space;
  vec_push(L->out->toks, t);
  L->space = 0;
  L->line_blank = 0;
  return &L->out->toks.v[L->out->toks.n - 1];
}

static void newline(lexer *L) {
  L->pos++;
  L->line++;
  L->line_pos = L->pos;
  L->line_blank = 1;
  L->space = 1;
}

static const char *trim_copy(lexer *L, int beg, int end) {
  while (beg < end && isspace((unsigned char)L->s[beg])) beg++;
  while (end > beg && isspace((unsigned char)L->s[end - 1])) end--;
  return arena_strndup(L->a, L->s + beg, (size_t)(end - beg));
}

/* `:` comment; `::` and `:[unit]` comments are kept as documentation. */
static void comment(lexer *L) {
  int start = L->pos, whole = L->line_blank;
  int dbl = peekc(L, 1) == ':';
  L->pos += dbl ? 2 : 1;
  int text_beg = L->pos;
  while (L->pos < L->len && L->s[L->pos] != '\n') L->pos++;
  int text_end = L->pos;
  L->space = 1;
  int p = text_beg;
  if (dbl)
    while (p < text_end && (L->s[p] == ' ' || L->s[p] == '\t')) p++;
  if (!dbl && (p >= text_end || L->s[p] != '[')) return; /* a plain comment */
  doc_comment dc = {0};
  dc.line = L->line;
  dc.col = start - L->line_pos + 1;
  dc.whole_line = whole;
  dc.is_double = dbl;
  if (p < text_end && L->s[p] == '[') {
    int q = p + 1;
    while (q < text_end && L->s[q] != ']') q++;
    if (q < text_end) {
      dc.unit = trim_copy(L, p + 1, q);
      p = q + 1;
    }
  }
  dc.text = trim_copy(L, dc.unit ? p : text_beg, text_end);
  vec_push(L->out->docs, dc);
}

/* A title line `*: text`, first non-blank `*` already seen at L->pos. */
static void title_line(lexer *L) {
  int beg = L->pos + 2;
  while (L->pos < L->len && L->s[L->pos] != '\n') L->pos++;
  int end = L->pos;
  while (end > beg && isspace((unsigned char)L->s[end - 1])) end--;
  if (end > beg && L->s[end - 1] == '*') end--;
  if (!L->out->title) {
    L->out->title = trim_copy(L, beg, end);
    L->out->title_line = L->line;
  }
  L->space = 1;
}

/* A section header `*NAME;`. Returns 1 when it was *END;. */
static int section_header(lexer *L) {
  int beg = L->pos;
  L->pos++;
  while (peekc(L, 0) == ' ' || peekc(L, 0) == '\t') L->pos++;
  int nbeg = L->pos;
  while (is_ident_char(peekc(L, 0))) L->pos++;
  int nend = L->pos;
  if (nend == nbeg) {
    diag_error(L->d, loc_at(L, beg),
               "a '*' at the start of a line begins a section header like '*TR;' or a title '*:'; "
               "a statement continued on this line is missing its ';'");
    return 0;
  }
  const char *name = arena_strndup(L->a, L->s + nbeg, (size_t)(nend - nbeg));
  int sect = -1;
  for (int i = 0; i <= SEC_END; i++)
    if (str_ieq(name, sec_names[i])) sect = i;
  while (peekc(L, 0) == ' ' || peekc(L, 0) == '\t') L->pos++;
  if (peekc(L, 0) == ';')
    L->pos++;
  else if (sect >= 0)
    diag_error(L->d, loc_at(L, L->pos), "missing ';' after the section header '*%s'", name);
  else
    while (peekc(L, 0) == ';') L->pos++;
  /* an unknown name is reported by the parser, which knows whether a statement was left open */
  token *t = push_tok(L, T_SECTION, beg);
  t->sect = (uint8_t)(sect < 0 ? SEC_UNKNOWN : sect);
  t->text = name;
  return sect == SEC_END;
}

static const struct {
  const char *s;
  double f;
} suffixes[] = {{"meg", 1e6}, {"me", 1e6}, {"pi", 3.14159265358979323846}, {"f", 1e-15}, {"p", 1e-12},
                {"n", 1e-9},  {"u", 1e-6}, {"m", 1e-3},                   {"k", 1e3},   {"g", 1e9},
                {"t", 1e12}};

static void number(lexer *L) {
  int beg = L->pos;
  while (isdigit(peekc(L, 0))) L->pos++;
  if (peekc(L, 0) == '.' && isdigit(peekc(L, 1))) {
    L->pos++;
    while (isdigit(peekc(L, 0))) L->pos++;
  }
  int c = peekc(L, 0);
  if ((c == 'e' || c == 'E') &&
      (isdigit(peekc(L, 1)) || ((peekc(L, 1) == '+' || peekc(L, 1) == '-') && isdigit(peekc(L, 2))))) {
    L->pos += 2;
    while (isdigit(peekc(L, 0))) L->pos++;
  }
  char buf[128];
  int n = L->pos - beg;
  double v;
  if (n < (int)sizeof buf) {
    memcpy(buf, L->s + beg, (size_t)n);
    buf[n] = 0;
    v = strtod(buf, NULL);
  } else {
    char *tmp = xstrndup(L->s + beg, (size_t)n);
    v = strtod(tmp, NULL);
    free(tmp);
  }
  if (is_ident_start(peekc(L, 0))) {
    int found = 0;
    for (size_t i = 0; i < sizeof suffixes / sizeof suffixes[0]; i++) {
      size_t sl = strlen(suffixes[i].s);
      if ((int)sl <= L->len - L->pos && str_ieqn(L->s + L->pos, suffixes[i].s, sl)) {
        v *= suffixes[i].f;
        L->pos += (int)sl;
        found = 1;
        break;
      }
    }
    if (!found || is_ident_char(peekc(L, 0))) {
      while (is_ident_char(peekc(L, 0))) L->pos++;
      diag_error(L->d, loc_at(L, beg),
                 "invalid number '%.*s': a number may be followed only by a scale suffix "
                 "(f p n u m k me meg g t pi)",
                 L->pos - beg, L->s + beg);
    }
  } else if (peekc(L, 0) == '.' && is_ident_start(peekc(L, 1))) {
    /* `2.x`: no such number */
    diag_error(L->d, loc_at(L, beg), "invalid number '%.*s.'", L->pos - beg, L->s + beg);
    L->pos++;
  }
  token *t = push_tok(L, T_NUM, beg);
  t->num = v;
}

static int selector_of(const char *s, int n) {
  for (int k = SEL_V; k <= SEL_ID2; k++)
    if ((int)strlen(sel_names[k]) == n && str_ieqn(s, sel_names[k], (size_t)n)) return k;
  return SEL_NONE;
}

static void identifier(lexer *L) {
  int beg = L->pos;
  while (is_ident_char(peekc(L, 0))) L->pos++;
  if (L->pos - beg == 2 && str_ieqn(L->s + beg, "EO", 2) && peekc(L, 0) == '@') {
    L->pos++;
    push_tok(L, T_EO, beg);
    return;
  }
  int sel = SEL_NONE, name_beg = beg;
  if (peekc(L, 0) == '.' && (is_ident_start(peekc(L, 1)) || isdigit(peekc(L, 1))) &&
      (sel = selector_of(L->s + beg, L->pos - beg)) != SEL_NONE) {
    L->pos++;
    name_beg = L->pos;
    if (isdigit(peekc(L, 0))) {
      while (isdigit(peekc(L, 0))) L->pos++;
      if (is_ident_start(peekc(L, 0)))
        diag_error(L->d, loc_at(L, name_beg), "a node name is an identifier or a digit string");
      while (is_ident_char(peekc(L, 0))) L->pos++;
    } else {
      while (is_ident_char(peekc(L, 0))) L->pos++;
    }
  }
  while (peekc(L, 0) == '.' && is_ident_start(peekc(L, 1))) {
    L->pos++;
    while (is_ident_char(peekc(L, 0))) L->pos++;
  }
  token *t = push_tok(L, T_IDENT, beg);
  t->sel = (uint8_t)sel;
  t->text = arena_strndup(L->a, L->s + name_beg, (size_t)(L->pos - name_beg));
}

static void string(lexer *L) {
  int beg = L->pos;
  L->pos++;
  while (L->pos < L->len && L->s[L->pos] != '"' && L->s[L->pos] != '\n') L->pos++;
  int content_end = L->pos;
  if (peekc(L, 0) == '"')
    L->pos++;
  else
    diag_error(L->d, loc_at(L, beg), "unterminated string: a string ends with '\"' on the same line");
  token *t = push_tok(L, T_STRING, beg);
  t->text = arena_strndup(L->a, L->s + beg + 1, (size_t)(content_end - beg - 1));
}

static void punct(lexer *L) {
  int beg = L->pos, c = peekc(L, 0), c1 = peekc(L, 1);
  tok_kind k;
  int n = 1;
  switch (c) {
    case ';': k = T_SEMI; break;
    case ',': k = T_COMMA; break;
    case '(': k = T_LPAREN; break;
    case ')': k = T_RPAREN; break;
    case '+': k = T_PLUS; break;
    case '-': k = T_MINUS; break;
    case '*': k = T_STAR; break;
    case '/': k = T_SLASH; break;
    case '^': k = T_CARET; break;
    case '%': k = T_PERCENT; break;
    case '&': k = T_AMP; break;
    case '|': k = T_BAR; break;
    case '=': k = c1 == '=' ? (n = 2, T_EQ) : T_ASSIGN; break;
    case '<': k = c1 == '=' ? (n = 2, T_LE) : c1 == '>' ? (n = 2, T_NE) : T_LT; break;
    case '>': k = c1 == '=' ? (n = 2, T_GE) : T_GT; break;
    case '!': k = c1 == '=' ? (n = 2, T_NE) : T_BANG; break;
    default:
      if (c >= 32 && c < 127)
        diag_error(L->d, loc_at(L, beg), "unexpected character '%c'", c);
      else
        diag_error(L->d, loc_at(L, beg), "unexpected byte 0x%02X", c);
      L->pos++;
      L->space = 1;
      return;
  }
  L->pos += n;
  push_tok(L, k, beg);
}

void lex_source(const mp_source *src, arena *a, mp_diags *d, lex_result *out) {
  memset(out, 0, sizeof *out);
  lexer L = {0};
  L.src = src;
  L.s = src->text;
  L.len = (int)src->len;
  L.line = 1;
  L.line_blank = 1;
  L.space = 1;
  L.a = a;
  L.d = d;
  L.out = out;
  while (L.pos < L.len) {
    int c = peekc(&L, 0);
    if (c == '\n') {
      newline(&L);
    } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
      L.pos++;
      L.space = 1;
    } else if (c == ':') {
      comment(&L);
    } else if (c == '*' && L.line_blank) {
      if (peekc(&L, 1) == ':')
        title_line(&L);
      else if (section_header(&L))
        break;
    } else if (isdigit(c) || (c == '.' && isdigit(peekc(&L, 1)))) {
      number(&L);
    } else if (is_ident_start(c)) {
      identifier(&L);
    } else if (c == '"') {
      string(&L);
    } else if (c == '@') {
      int beg = L.pos;
      L.pos++;
      if (is_ident_start(peekc(&L, 0))) {
        int nb = L.pos;
        while (is_ident_char(peekc(&L, 0))) L.pos++;
        token *t = push_tok(&L, T_AT, beg);
        t->text = arena_strndup(a, L.s + nb, (size_t)(L.pos - nb));
      } else {
        diag_error(d, loc_at(&L, beg), "'@' must be followed directly by a submodel name");
      }
    } else {
      punct(&L);
    }
  }
  token eof = {0};
  eof.kind = T_EOF;
  eof.line = L.line;
  eof.col = L.pos - L.line_pos + 1;
  eof.beg = eof.end = L.pos;
  eof.space_before = 1;
  vec_push(out->toks, eof);
}

void lex_result_free(lex_result *r) {
  vec_free(r->toks);
  vec_free(r->docs);
}

const char *tok_kind_name(tok_kind k) {
  static const char *names[T__COUNT] = {
      "end of file", "number", "name", "string", "submodel reference", "'EO@'", "section header",
      "';'", "','", "'('", "')'", "'='", "'<'", "'<='", "'>'", "'>='", "'=='", "'<>'",
      "'+'", "'-'", "'*'", "'/'", "'^'", "'!'", "'%'", "'&'", "'|'"};
  return k < T__COUNT ? names[k] : "?";
}
