/* lex.h — the lexer of the problem language (language.md section 1).
 *
 * lex_source() turns a whole source into an array of tokens in one pass. Comments do not become
 * tokens; documentation comments (`::` and `:[unit]`) are kept in a side list with their
 * positions so the parser can attach them to the names they document. Title lines and section
 * headers are recognised here because they depend on the position in the line.
 */
#ifndef MPSIM_LEX_H
#define MPSIM_LEX_H

#include "diag.h"

typedef enum tok_kind {
  T_EOF,
  T_NUM,        /* num */
  T_IDENT,      /* text: a name, possibly dotted (car.spring); sel != SEL_NONE for V.x etc. */
  T_STRING,     /* text: contents without quotes */
  T_AT,         /* @NAME: text = NAME */
  T_EO,         /* EO@ */
  T_SECTION,    /* *NAME; : sect = SEC_... (SEC_UNKNOWN for another name), text = NAME */
  T_SEMI, T_COMMA, T_LPAREN, T_RPAREN, T_ASSIGN, /* ; , ( ) = */
  T_LT, T_LE, T_GT, T_GE, T_EQ, T_NE,          /* < <= > >= == (<> or !=) */
  T_PLUS, T_MINUS, T_STAR, T_SLASH, T_CARET,   /* + - * / ^ */
  T_BANG, T_PERCENT, T_AMP, T_BAR,             /* ! % & | */
  T__COUNT
} tok_kind;

/* Variable selectors of language.md 5.2. */
typedef enum sel_kind { SEL_NONE, SEL_V, SEL_I, SEL_VD, SEL_ID, SEL_V2, SEL_I2, SEL_VD2, SEL_ID2 } sel_kind;
extern const char *const sel_names[];  /* "", "V", "I", ... */

/* Section kinds; the order is that of the file-name suffixes of analyses.md 4. */
typedef enum sec_kind { SEC_SYSTEM, SEC_TR, SEC_AC, SEC_PZ, SEC_TRA, SEC_FRE, SEC_END, SEC_UNKNOWN } sec_kind;
extern const char *const sec_names[];

typedef struct token {
  uint8_t kind;       /* tok_kind */
  uint8_t sel;        /* sel_kind for T_IDENT */
  uint8_t sect;       /* sec_kind for T_SECTION */
  uint8_t space_before; /* white space or a comment precedes this token */
  int line, col;
  int beg, end;       /* byte offsets of the token's text in the source */
  const char *text;   /* T_IDENT (without selector), T_STRING, T_AT, T_SECTION; arena */
  double num;         /* T_NUM */
} token;

/* A documentation comment: `::text`, or `:[unit] text` with a single colon. */
typedef struct doc_comment {
  int line, col;
  int whole_line;     /* nothing but white space before it on its line */
  int is_double;      /* `::` */
  const char *unit;   /* NULL when the text does not start with [unit] */
  const char *text;   /* the description, trimmed (may be "") */
} doc_comment;

typedef struct lex_result {
  VEC(token) toks;    /* ends with T_EOF */
  VEC(doc_comment) docs;
  const char *title;  /* first title line, or NULL */
  int title_line;
} lex_result;

/* Lexes src. Strings are allocated from a; errors are added to d (lexing goes on after an
 * error, skipping the bad characters). */
void lex_source(const mp_source *src, arena *a, mp_diags *d, lex_result *out);
void lex_result_free(lex_result *r);

const char *tok_kind_name(tok_kind k);  /* for messages: "';'", "number", "name", ... */

#endif
