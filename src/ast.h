/* ast.h — the syntax tree produced by parse.c.
 *
 * The tree is a faithful, unresolved picture of the file: names are strings as written, and
 * every node keeps its position. All memory comes from the parse's arena.
 */
#ifndef MPSIM_AST_H
#define MPSIM_AST_H

#include "diag.h"
#include "lex.h"

/* ---- expressions -------------------------------------------------------------------------- */

typedef enum ae_kind { AE_NUM, AE_NAME, AE_UNARY, AE_BINARY, AE_CALL } ae_kind;

/* Operators; the binary ones in precedence groups of language.md 5.1. */
typedef enum ae_op {
  OP_OR, OP_AND,
  OP_LT, OP_LE, OP_GT, OP_GE, OP_EQ, OP_NE,
  OP_ADD, OP_SUB, OP_MUL, OP_DIV, OP_POW,
  OP_NEG, OP_PLUS, OP_NOT, OP_DDT,   /* unary: - + ! % */
} ae_op;
extern const char *const ae_op_text[];

typedef struct ast_expr ast_expr;
struct ast_expr {
  uint8_t kind;     /* ae_kind */
  uint8_t op;       /* ae_op for AE_UNARY / AE_BINARY */
  uint8_t sel;      /* sel_kind for AE_NAME */
  uint8_t digits;   /* AE_NUM written as a plain digit string (may name a node) */
  mp_loc loc;
  int beg, end;     /* source text span */
  double num;       /* AE_NUM */
  const char *name; /* AE_NAME (dotted name without selector), AE_CALL (function name) */
  int nargs;
  ast_expr **args;  /* AE_UNARY: 1, AE_BINARY: 2, AE_CALL: nargs */
};

/* ---- documentation ------------------------------------------------------------------------ */

typedef struct ast_doc {
  const char *unit; /* NULL when none */
  const char *text; /* NULL when none */
} ast_doc;

/* ---- system statements ------------------------------------------------------------------- */

typedef enum st_kind {
  ST_DEF,     /* name = value */
  ST_ELEM,    /* name > TYPE poles = value, or name poles = value */
  ST_CALL,    /* name > @SUB actuals / params */
  ST_UFUNC,   /* name /KIND/ data */
  ST_SYSVAR,  /* SYSVAR names */
  ST_EQ,      /* lhs = rhs (implicit equation, or DEF later reclassified by SYSVAR) */
} st_kind;

/* Element types of the table in language.md 3.2. */
typedef enum el_type { EL_C, EL_L, EL_G, EL_R, EL_E, EL_J, EL_S, EL_T, EL_Y, EL_N, EL_M,
                       EL_BI, EL_BD, EL_BS, EL_BT, EL__COUNT } el_type;
extern const char *const el_type_names[];
/* Element type for a type code (case-insensitive, exact). -1 if none. */
int el_type_lookup(const char *code);
/* Type from an element name's leading letters (longest code first); -1 if none. */
int el_type_from_name(const char *name);

typedef struct ast_name {
  const char *name;   /* as written; digit strings included ("0" is the reference) */
  mp_loc loc;
} ast_name;

typedef struct ast_pole {
  ast_name a;         /* first node (the + pole) */
  ast_name b;         /* second node; name NULL when the pole was written as one node */
} ast_pole;

typedef enum uf_kind { UF_TAB, UF_LIN, UF_POL } uf_kind;

typedef struct ast_keyval {
  const char *key;    /* NULL for a positional value */
  mp_loc loc;
  ast_expr *value;
} ast_keyval;

typedef struct ast_stmt {
  uint8_t kind;       /* st_kind */
  uint8_t el_type;    /* ST_ELEM */
  uint8_t explicit_type; /* ST_ELEM written as `name > TYPE ...` */
  mp_loc loc;         /* first token */
  ast_name name;      /* ST_DEF, ST_ELEM, ST_CALL, ST_UFUNC; ST_EQ from a DEF: the lhs name */
  ast_doc doc;
  /* ST_ELEM */
  int npoles;
  ast_pole poles[2];
  ast_expr *value;    /* ST_DEF/ST_ELEM value, ST_EQ right side; NULL for N */
  ast_expr *lhs;      /* ST_EQ left side */
  int nnum, nden;     /* BT: numerator and denominator coefficients */
  ast_expr **num, **den;
  /* ST_CALL */
  ast_name sub;       /* submodel name (without @) */
  int nactuals;
  ast_expr **actuals;
  ast_doc *actual_docs;   /* documentation of actuals that declare a new signal */
  int nparams;
  ast_keyval *params; /* key NULL: positional */
  /* ST_UFUNC */
  uint8_t uf_kind;
  int ndata;
  ast_keyval *data;   /* TAB, POL: positional values; LIN: keys */
  const char *file;   /* TAB FILE "name" */
  mp_loc file_loc;
  /* ST_SYSVAR */
  int nnames;
  ast_name *names;
} ast_stmt;

/* ---- submodel definitions (language.md 4.2) ----------------------------------------------- */

typedef struct ast_param {
  ast_name name;
  ast_expr *dflt;     /* NULL: must be given */
  ast_doc doc;
} ast_param;

typedef struct ast_submodel {
  ast_name name;
  ast_doc doc;
  int nterms;
  ast_name *terms;
  ast_doc *term_docs;
  int nparams;
  ast_param *params;
  VEC(ast_stmt *) body;
  mp_loc end_loc;     /* EO@ */
} ast_submodel;

/* ---- analysis sections (analyses.md) ----------------------------------------------------- */

typedef enum an_kind {
  AN_DC,      /* DC; or DC p = a, b [, n]; (name set for a sweep) */
  AN_TR,      /* TR t0 tf */
  AN_IC,      /* IC target = value, ... (targets in items, values in exprs) */
  AN_PRINT,   /* PRINT [(n)] items */
  AN_SWEEP,   /* SWEEP p = v1, ...; or SWEEP p = a, b, n LIN; */
  AN_FOURIER, /* FOURIER (T, n) items */
  AN_OPT,     /* OPT key = value, ... */
  AN_INPUT,   /* INPUT src */
  AN_OUTPUT,  /* OUTPUT items */
  AN_AC,      /* AC [LIN] f1 f2 [n] */
  AN_PZ,      /* PZ */
  AN_TRA,     /* TRA t0 tf [n] */
  AN_STEP, AN_IMPULSE,
  AN_FRE,     /* FRE [LIN] f1 f2 [n] */
  AN__COUNT
} an_kind;
extern const char *const an_kind_names[];

typedef struct ast_astmt {
  uint8_t kind;       /* an_kind */
  uint8_t lin;        /* AC LIN, FRE LIN, SWEEP ... LIN */
  mp_loc loc;
  ast_name name;      /* DC sweep / SWEEP parameter, INPUT source */
  int nexprs;
  ast_expr **exprs;   /* numbers of TR, AC, TRA, FRE, DC sweep, SWEEP values, FOURIER (T, n), IC/OPT values */
  ast_expr *count;    /* PRINT (n) */
  int nitems;
  ast_expr **items;   /* PRINT, FOURIER, OUTPUT items; IC targets */
  ast_doc *item_docs; /* units written after an item: `Fsum; :[N]` */
  ast_name *keys;     /* OPT keys (nexprs of them) */
} ast_astmt;

typedef struct ast_section {
  uint8_t kind;       /* sec_kind */
  int index;          /* 1-based among analysis sections */
  mp_loc loc;
  VEC(ast_astmt *) stmts;
} ast_section;

typedef struct ast_file {
  const mp_source *src;
  const char *title;
  VEC(ast_submodel *) submodels;
  VEC(ast_stmt *) system;
  int has_system;
  mp_loc system_loc;
  VEC(ast_section *) sections;
} ast_file;

/* The text of an expression as written (trimmed), from the arena. */
const char *ast_expr_text(const ast_expr *e, arena *a);

/* ---- the parser (parse.c) ------------------------------------------------------------------- */

/* Parses a problem file, or with library != 0 a library file (submodel definitions only).
 * Errors go to d; the tree holds every statement that parsed. Never returns NULL. */
ast_file *parse_source(const mp_source *src, int library, arena *a, mp_diags *d);
/* Parses one expression filling the whole source (for -D values). NULL after an error. */
ast_expr *parse_expr_source(const mp_source *src, arena *a, mp_diags *d);

#endif
