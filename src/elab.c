/* elab.c — syntax tree to flat model (language.md sections 3-5).
 *
 * Each scope (the system, or one submodel instance) is elaborated in two passes. The first
 * declares every name of the scope — definitions, elements, the nodes their poles create, the
 * signals blocks and calls produce, SYSVARs, functions, instances — so statement order does not
 * matter. The second resolves: definitions on demand (with cycle detection), element values,
 * equations, then each call, whose body becomes a child scope with its terminals bound to the
 * caller's nodes, signals or expressions. Parameters fold into numbers; -D overrides (and the
 * sweeps, which re-elaborate) replace top-level parameter values.
 */
#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

const char *const opt_names[OPT__COUNT] = {"rtol", "atol", "hmax", "hmin", "h0", "maxord", "maxsteps"};

/* ---- scopes and entities ---------------------------------------------------------------------- */

typedef enum ent_kind { ENT_NODE, ENT_ELEM, ENT_SIGNAL, ENT_SYSVAR, ENT_DEF, ENT_UFN, ENT_INST, ENT_TERM, ENT_PARAM } ent_kind;
static const char *const ent_names[] = {"node", "element", "signal", "SYSVAR unknown", "definition",
                                        "function", "submodel instance", "terminal", "parameter"};

typedef struct entity {
  uint8_t kind;
  int index;
  const char *name;   /* as first written */
  mp_loc loc;
} entity;

typedef struct ldef {       /* a definition of the scope */
  const ast_stmt *st;
  int state;                /* 0 unresolved, 1 resolving, 2 done */
  xnode *x;                 /* NULL after an error */
  int param;                /* index into model params, or -1 */
} ldef;

typedef struct lufn {       /* a user function of the scope */
  const ast_stmt *st;
  int state;                /* 0 unbuilt, 1 building, 2 built */
  int index;                /* pool index, -1 after an error */
} lufn;

enum { TERM_INPUT, TERM_NODE, TERM_OUTPUT };

typedef struct binding {
  int kind;                 /* TERM_... */
  int index;                /* node or signal */
  xnode *x;                 /* TERM_INPUT: the actual's value */
} binding;

typedef struct scope scope;
typedef struct pending_call {
  const ast_stmt *st;
  const ast_submodel *sub;
  const ast_file *file;     /* where sub is defined */
  const uint8_t *kinds;     /* terminal kinds */
  int *actual_index;        /* node / signal declared for each actual (-1 for inputs) */
  int inst;                 /* index into the scope's children */
  int started;              /* instantiated, or being instantiated */
} pending_call;

struct scope {
  scope *parent;
  const char *prefix;       /* "" or "inst.sub." */
  const ast_file *file;     /* where this scope's statements were written */
  const ast_submodel *sub;  /* NULL for the system */
  VEC(entity) ents;
  strmap names;
  VEC(ldef) defs;
  VEC(lufn) ufns;
  binding *terms;
  double *pvals;
  VEC(scope *) children;
  VEC(pending_call) calls;
  VEC(const ast_stmt *) elems;   /* statement of every element, same order as elem_index */
  VEC(int) elem_index;
  VEC(const ast_stmt *) eqs;
  int nsysvars;
  mp_loc sysvar_loc;
};

typedef struct subinfo {
  const ast_submodel *sub;
  const ast_file *file;
  uint8_t *kinds;
  int state;                /* 1 classifying, 2 done, 3 failed */
} subinfo;

typedef struct libfile {
  char *path;
  ast_file *ast;            /* NULL when it failed to parse */
} libfile;

typedef struct elab {
  mp_model *m;
  mp_diags *d;
  const elab_opts *o;
  const ast_file *file;
  arena *a;                 /* the model's arena */
  char *dir;                /* the problem file's folder */
  VEC(libfile) libs;
  ast_file *stdlib;
  VEC(subinfo) infos;
  VEC(const ast_submodel *) stack;  /* instantiation chain, for recursion */
  VEC(const ast_submodel *) cstack; /* classification chain, for recursion */
  VEC(ldef *) defstack;             /* resolution chain, for cycles */
  VEC(scope *) defstack_scope;
  ast_expr **define_exprs;          /* parsed -D values */
  int *define_used;
  scope *top;
  int in_system;            /* resolving system expressions (marks used variables) */
  int depth;
} elab;

static void scope_free(scope *s) {
  if (!s) return;
  for (int i = 0; i < s->children.n; i++) scope_free(s->children.v[i]);
  vec_free(s->children);
  vec_free(s->ents);
  strmap_free(&s->names);
  vec_free(s->defs);
  vec_free(s->ufns);
  for (int i = 0; i < s->calls.n; i++) free(s->calls.v[i].actual_index);
  vec_free(s->calls);
  vec_free(s->elems);
  vec_free(s->elem_index);
  vec_free(s->eqs);
  free(s->terms);
  free(s->pvals);
  free(s);
}

static const char *full_name(elab *E, scope *S, const char *name) {
  if (!S->prefix[0]) return name;
  return arena_printf(E->a, "%s%s", S->prefix, name);
}

/* ---- model building ---------------------------------------------------------------------------- */

static int new_var(elab *E, mv_kind k, int index) {
  m_var v = {(uint8_t)k, 0, index, -1};
  vec_push(E->m->vars, v);
  return E->m->vars.n - 1;
}

/* A variable and its derivative variable. */
static int new_var_pair(elab *E, mv_kind k, mv_kind kd, int index, int *dvar) {
  int v = new_var(E, k, index);
  int d = new_var(E, kd, index);
  E->m->vars.v[v].deriv = d;
  *dvar = d;
  return v;
}

static int new_node(elab *E, const char *name, mp_loc loc) {
  m_node n = {name, loc, 0, 0};
  int idx = E->m->nodes.n;
  n.v = new_var_pair(E, MV_NODE_V, MV_NODE_VD, idx, &n.vd);
  vec_push(E->m->nodes, n);
  return idx;
}

static int new_signal(elab *E, const char *name, mp_loc loc) {
  m_signal s = {name, loc, 0, 0, -1, {0, 0}};
  int idx = E->m->signals.n;
  s.var = new_var_pair(E, MV_SIGNAL, MV_SIGNAL_D, idx, &s.dvar);
  vec_push(E->m->signals, s);
  return idx;
}

static xnode *mvar(elab *E, int var) {
  if (E->in_system) E->m->vars.v[var].used = 1;
  return x_var(E->m->pool, var);
}

/* ---- declarations ------------------------------------------------------------------------------ */

static entity *lookup_local(scope *S, const char *name) {
  int i = strmap_get(&S->names, name, -1);
  return i < 0 ? NULL : &S->ents.v[i];
}

/* "line N" for messages, in the caller's buffer. */
typedef struct where_buf {
  char s[32];
} where_buf;

static const char *where_at(const mp_loc *l, where_buf *b) {
  if (l->line > 0)
    snprintf(b->s, sizeof b->s, "line %d", l->line);
  else
    snprintf(b->s, sizeof b->s, "the command line");
  return b->s;
}
#define where(l) where_at((l), &(where_buf){{0}})

/* Declares name in S; on a clash reports both places and returns -1. */
static int declare(elab *E, scope *S, const char *name, ent_kind k, int index, mp_loc loc) {
  if (str_ieq(name, "time") || str_ieq(name, "pi")) {
    diag_error(E->d, loc, "'%s' is reserved (time is the independent variable, pi is 3.14159...)", name);
    return -1;
  }
  entity e = {(uint8_t)k, index, name, loc};
  int idx = S->ents.n;
  int old = strmap_put(&S->names, name, idx);
  if (old >= 0) {
    const entity *o = &S->ents.v[old];
    int case_differs = strcmp(o->name, name) != 0;
    diag_error(E->d, loc, "'%s' is already used for the %s '%s' (%s)%s", name, ent_names[o->kind], o->name,
               where(&o->loc), case_differs ? "; names are case-insensitive" : "");
    return -1;
  }
  vec_push(S->ents, e);
  return idx;
}

static int is_builtin_name(const char *name) { return xfn_lookup(name) >= 0; }

/* The node a pole names in S: the reference, a terminal's node, an existing node, or a new one. */
static int declare_node(elab *E, scope *S, const ast_name *n) {
  if (strcmp(n->name, "0") == 0) return 0;
  entity *e = lookup_local(S, n->name);
  if (e) {
    if (e->kind == ENT_NODE) return e->index;
    if (e->kind == ENT_TERM && S->terms[e->index].kind == TERM_NODE) return S->terms[e->index].index;
    diag_error(E->d, n->loc, "'%s' is used as a node here but is the %s '%s' (%s)%s", n->name, ent_names[e->kind],
               e->name, where(&e->loc), strcmp(e->name, n->name) ? "; names are case-insensitive" : "");
    return -1;
  }
  if (strchr(n->name, '.')) {
    /* a node inside an instance: resolved when the instance exists, so it must exist already */
    diag_error(E->d, n->loc, "'%s': a pole names a node of this scope (connect to a submodel through its terminals)",
               n->name);
    return -1;
  }
  int idx = new_node(E, full_name(E, S, n->name), n->loc);
  if (declare(E, S, n->name, ENT_NODE, idx, n->loc) < 0) return -1;
  return idx;
}

/* The signal a block output or a call's output actual names. */
static int declare_signal(elab *E, scope *S, const ast_name *n, int producer_elem) {
  entity *e = lookup_local(S, n->name);
  if (e && e->kind == ENT_TERM && S->terms[e->index].kind == TERM_OUTPUT) {
    int sig = S->terms[e->index].index;
    if (producer_elem >= 0) E->m->signals.v[sig].elem = producer_elem;
    return sig;
  }
  if (e && e->kind == ENT_SIGNAL) {
    diag_error(E->d, n->loc, "the signal '%s' is already produced by another block or call (%s)", n->name,
               where(&e->loc));
    return -1;
  }
  if (strchr(n->name, '.')) {
    diag_error(E->d, n->loc, "'%s': an output signal is named with a plain name", n->name);
    return -1;
  }
  int idx = new_signal(E, full_name(E, S, n->name), n->loc);
  E->m->signals.v[idx].elem = producer_elem;
  if (declare(E, S, n->name, ENT_SIGNAL, idx, n->loc) < 0) return -1;
  return idx;
}

/* ---- submodel lookup (language.md 4.3) --------------------------------------------------------- */

static const ast_submodel *find_in_file(const ast_file *f, const char *name) {
  if (!f) return NULL;
  for (int i = 0; i < f->submodels.n; i++)
    if (str_ieq(f->submodels.v[i]->name.name, name)) return f->submodels.v[i];
  return NULL;
}

/* NAME.dyn in dir, compared without regard to case. Returns a malloc'ed path or NULL. */
static char *find_lib_file(const char *dir, const char *name) {
  DIR *dp = opendir(dir && *dir ? dir : ".");
  if (!dp) return NULL;
  char want[512];
  snprintf(want, sizeof want, "%s.dyn", name);
  char *found = NULL;
  struct dirent *de;
  while ((de = readdir(dp))) {
    if (str_ieq(de->d_name, want)) {
      strbuf b = {0};
      sb_printf(&b, "%s%s%s", dir && *dir ? dir : ".", "/", de->d_name);
      found = sb_take(&b);
      break;
    }
  }
  closedir(dp);
  return found;
}

static ast_file *load_library(elab *E, const char *path, mp_loc from) {
  for (int i = 0; i < E->libs.n; i++)
    if (strcmp(E->libs.v[i].path, path) == 0) return E->libs.v[i].ast;
  libfile lf = {xstrdup(path), NULL};
  mp_source *src = diag_read_source(E->d, path);
  if (!src) {
    diag_error(E->d, from, "cannot read the submodel library '%s': %s", path, strerror(errno));
  } else {
    int before = E->d->nerrors;
    ast_file *f = parse_source(src, 1, E->a, E->d);
    if (E->d->nerrors == before) lf.ast = f;
  }
  vec_push(E->libs, lf);
  return lf.ast;
}

/* Finds @name as called from file `from`; sets *where_file to the file that defines it. */
static const ast_submodel *find_submodel(elab *E, const char *name, const ast_file *from, mp_loc loc,
                                         const ast_file **where_file, int report) {
  const ast_submodel *m = find_in_file(from, name);
  if (m) {
    *where_file = from;
    return m;
  }
  if (from != E->file && (m = find_in_file(E->file, name))) {
    *where_file = E->file;
    return m;
  }
  VEC(const char *) dirs = {0};
  vec_push(dirs, E->dir);
  for (int i = 0; i < E->o->nlibdirs; i++) vec_push(dirs, E->o->libdirs[i]);
  char *pathcopy = E->o->mpsim_path ? xstrdup(E->o->mpsim_path) : NULL;
  if (pathcopy)
    for (char *tok = strtok(pathcopy, ":"); tok; tok = strtok(NULL, ":"))
      if (*tok) vec_push(dirs, tok);
  for (int i = 0; i < dirs.n && !m; i++) {
    char *path = find_lib_file(dirs.v[i], name);
    if (!path) continue;
    ast_file *lib = load_library(E, path, loc);
    if (!lib) {
      free(path);
      vec_free(dirs);
      free(pathcopy);
      return NULL;
    }
    m = find_in_file(lib, name);
    if (!m && report) diag_error(E->d, loc, "the library file '%s' does not define the submodel '%s'", path, name);
    *where_file = lib;
    free(path);
    vec_free(dirs);
    free(pathcopy);
    return m;
  }
  vec_free(dirs);
  free(pathcopy);
  if ((m = find_in_file(E->stdlib, name))) {
    *where_file = E->stdlib;
    return m;
  }
  if (!report) return NULL;
  /* suggestion among the known definitions */
  const char *best = NULL;
  int bestd = 3;
  const ast_file *files[] = {from, E->file, E->stdlib};
  for (int k = 0; k < 3; k++)
    for (int i = 0; files[k] && i < files[k]->submodels.n; i++) {
      int dd = str_edit_distance(name, files[k]->submodels.v[i]->name.name, 2);
      if (dd < bestd) {
        bestd = dd;
        best = files[k]->submodels.v[i]->name.name;
      }
    }
  if (best)
    diag_error(E->d, loc, "unknown submodel '@%s'; did you mean '@%s'?", name, best);
  else
    diag_error(E->d, loc,
               "unknown submodel '@%s' (looked in the problem file, %s.dyn in its folder, -L folders, "
               "MPSIM_PATH and the standard library)",
               name, name);
  return NULL;
}

/* ---- terminal classification (language.md 4.2) ------------------------------------------------ */

static int is_physical(int type) { return type < EL_M; }
static int is_block(int type) { return type >= EL_BI; }

static int term_index(const ast_submodel *sub, const char *name) {
  for (int i = 0; i < sub->nterms; i++)
    if (str_ieq(sub->terms[i].name, name)) return i;
  return -1;
}

static void mark_term(elab *E, const ast_submodel *sub, uint8_t *kinds, const char *name, int kind, mp_loc loc) {
  int t = term_index(sub, name);
  if (t < 0) return;
  if (kinds[t] != TERM_INPUT && kinds[t] != kind) {
    diag_error(E->d, loc, "the terminal '%s' of '%s' is used both as a node and as an output signal", name,
               sub->name.name);
    return;
  }
  kinds[t] = (uint8_t)kind;
}

static subinfo *classify(elab *E, const ast_submodel *sub, const ast_file *file);

static subinfo *info_of(elab *E, const ast_submodel *sub) {
  for (int i = 0; i < E->infos.n; i++)
    if (E->infos.v[i].sub == sub) return &E->infos.v[i];
  return NULL;
}

static subinfo *classify(elab *E, const ast_submodel *sub, const ast_file *file) {
  subinfo *si = info_of(E, sub);
  if (si) return si;
  subinfo n = {sub, file, xcalloc((size_t)(sub->nterms ? sub->nterms : 1), 1), 1};
  vec_push(E->infos, n);
  vec_push(E->cstack, sub);
  int idx = E->infos.n - 1, failed = 0;
  uint8_t *kinds = n.kinds;
  for (int i = 0; i < sub->body.n; i++) {
    const ast_stmt *st = sub->body.v[i];
    if (st->kind == ST_ELEM && is_physical(st->el_type)) {
      for (int p = 0; p < st->npoles; p++) {
        mark_term(E, sub, kinds, st->poles[p].a.name, TERM_NODE, st->poles[p].a.loc);
        if (st->poles[p].b.name) mark_term(E, sub, kinds, st->poles[p].b.name, TERM_NODE, st->poles[p].b.loc);
      }
    } else if (st->kind == ST_ELEM && is_block(st->el_type) && st->npoles >= 1) {
      mark_term(E, sub, kinds, st->poles[0].a.name, TERM_OUTPUT, st->poles[0].a.loc);
    } else if (st->kind == ST_CALL) {
      const ast_file *wf = NULL;
      /* an unknown callee is reported when the call is declared */
      const ast_submodel *callee = find_submodel(E, st->sub.name, file, st->sub.loc, &wf, 0);
      if (!callee) continue;
      subinfo *ci = classify(E, callee, wf);
      if (ci->state == 1) {
        /* the callee is being classified: a cycle of submodels */
        strbuf b = {0};
        int k = E->cstack.n - 1;
        while (k > 0 && E->cstack.v[k] != callee) k--;
        for (; k < E->cstack.n; k++) sb_printf(&b, "%s -> ", E->cstack.v[k]->name.name);
        sb_puts(&b, callee->name.name);
        diag_error(E->d, st->sub.loc, "recursive submodel: %s (a submodel cannot contain itself)", sb_str(&b));
        sb_free(&b);
        failed = 1;
        continue;
      }
      if (ci->state != 2) {
        failed = 1;
        continue;
      }
      for (int a = 0; a < st->nactuals && a < callee->nterms; a++) {
        const ast_expr *ac = st->actuals[a];
        if (ac->kind != AE_NAME || ac->sel != SEL_NONE) continue;
        if (ci->kinds[a] != TERM_INPUT) mark_term(E, sub, kinds, ac->name, ci->kinds[a], ac->loc);
      }
    }
  }
  E->cstack.n--;
  si = &E->infos.v[idx];
  si->state = failed ? 3 : 2;
  return si;
}

/* ---- expressions ------------------------------------------------------------------------------- */

static xnode *resolve(elab *E, scope *S, const ast_expr *e);
static xnode *resolve_def(elab *E, scope *S, ldef *ld);
static int build_ufn(elab *E, scope *S, lufn *u);

static int env_dvar(void *user, int var) {
  mp_model *m = user;
  return m->vars.v[var].deriv;
}

static xnode *env_defbody(void *user, int var) {
  mp_model *m = user;
  return m->vars.v[var].kind == MV_DEF ? m->defs.v[m->vars.v[var].index].x : NULL;
}

static xnode *ddt(elab *E, xnode *x, mp_loc loc, const char *what) {
  xenv env = {E->m, env_dvar, env_defbody};
  int bad = -1;
  xnode *r = x_ddt(E->m->pool, x, &env, &bad);
  if (!r) {
    strbuf b = {0};
    model_var_name(E->m, bad, &b);
    diag_error(E->d, loc, "the time derivative of %s needs the derivative of '%s', which is not available "
               "(second derivatives are not supported)", what, sb_str(&b));
    sb_free(&b);
  }
  return r;
}

static void suggest(elab *E, scope *S, const char *name, strbuf *out) {
  const char *best = NULL;
  int bestd = (int)strlen(name) <= 3 ? 1 : 2;
  bestd++;
  for (int i = 0; i < S->ents.n; i++) {
    int d = str_edit_distance(name, S->ents.v[i].name, 2);
    if (d < bestd) {
      bestd = d;
      best = S->ents.v[i].name;
    }
  }
  if (best) sb_printf(out, "; did you mean '%s'?", best);
}

static void instantiate(elab *E, scope *S, pending_call *pc);

/* Finds a possibly dotted name from S (instance.name). Reports and returns NULL when absent. */
static entity *lookup(elab *E, scope *S, const char *name, mp_loc loc, scope **found_in) {
  const char *dot = strchr(name, '.');
  if (!dot) {
    entity *e = lookup_local(S, name);
    if (!e) {
      strbuf b = {0};
      suggest(E, S, name, &b);
      diag_error(E->d, loc, "undefined name '%s'%s", name, sb_str(&b));
      sb_free(&b);
      return NULL;
    }
    *found_in = S;
    return e;
  }
  char head[256];
  size_t n = (size_t)(dot - name);
  if (n >= sizeof head) n = sizeof head - 1;
  memcpy(head, name, n);
  head[n] = 0;
  entity *e = lookup_local(S, head);
  if (!e) {
    strbuf b = {0};
    suggest(E, S, head, &b);
    diag_error(E->d, loc, "undefined name '%s' in '%s'%s", head, name, sb_str(&b));
    sb_free(&b);
    return NULL;
  }
  if (e->kind != ENT_INST) {
    diag_error(E->d, loc, "'%s' is a %s, not a submodel instance, so '%s' names nothing", head, ent_names[e->kind], name);
    return NULL;
  }
  scope *child = S->children.v[e->index];
  if (!child) {
    /* instances are made after the scope's own statements; one named earlier is made now */
    for (int i = 0; i < S->calls.n; i++)
      if (S->calls.v[i].inst == e->index && !S->calls.v[i].started) {
        int in_sys = E->in_system;
        instantiate(E, S, &S->calls.v[i]);
        E->in_system = in_sys;
      }
    child = S->children.v[e->index];
  }
  if (!child) {
    diag_error(E->d, loc, "the instance '%s' could not be elaborated", head);
    return NULL;
  }
  return lookup(E, child, dot + 1, loc, found_in);
}

static xnode *node_v(elab *E, int node) { return node == 0 ? x_num(E->m->pool, 0) : mvar(E, E->m->nodes.v[node].v); }
static xnode *node_vd(elab *E, int node) { return node == 0 ? x_num(E->m->pool, 0) : mvar(E, E->m->nodes.v[node].vd); }

static int is_four_pole(int type) { return type == EL_T || type == EL_Y || type == EL_N; }

/* A selector applied to an element: V.e, I.e, VD.e, ID.e and the pair-2 forms. */
static xnode *elem_sel(elab *E, int ei, int sel, const ast_expr *e) {
  m_elem *el = &E->m->elems.v[ei];
  xpool *p = E->m->pool;
  const char *nm = el->name;
  int pair2 = sel == SEL_V2 || sel == SEL_I2 || sel == SEL_VD2 || sel == SEL_ID2;
  if (pair2 && !is_four_pole(el->type)) {
    diag_error(E->d, e->loc, "%s.%s: '%s' is a two-pole %s element; only T, Y and N elements have a second pole pair",
               sel_names[sel], e->name, nm, el_type_names[el->type]);
    return NULL;
  }
  if (is_block(el->type)) {
    const m_signal *s = &E->m->signals.v[el->out];
    if (sel == SEL_V) return mvar(E, s->var);
    if (sel == SEL_VD) return mvar(E, s->dvar);
    diag_error(E->d, e->loc, "%s.%s: '%s' is a block, which has no through variable; use its output '%s'",
               sel_names[sel], e->name, nm, s->name);
    return NULL;
  }
  if (el->type == EL_M) {
    diag_error(E->d, e->loc, "%s.%s: '%s' is a mutual inductance (M), which has no variables of its own; "
               "use those of the coupled L elements", sel_names[sel], e->name, nm);
    return NULL;
  }
  const int *n = pair2 ? el->n + 2 : el->n;
  switch (sel) {
    case SEL_V: case SEL_V2: return x_sub(p, node_v(E, n[0]), node_v(E, n[1]));
    case SEL_VD: case SEL_VD2: return x_sub(p, node_vd(E, n[0]), node_vd(E, n[1]));
    case SEL_I: return mvar(E, el->i);
    case SEL_ID: return mvar(E, el->id);
    case SEL_I2: return mvar(E, el->i2);
    case SEL_ID2: return mvar(E, el->id2);
    default: return NULL;
  }
}

static xnode *resolve_name(elab *E, scope *S, const ast_expr *e) {
  xpool *p = E->m->pool;
  if (e->sel == SEL_NONE && str_ieq(e->name, "time")) return x_time(p);
  if (e->sel == SEL_NONE && str_ieq(e->name, "pi")) return x_num(p, 3.14159265358979323846);
  scope *in = NULL;
  entity *ent = lookup(E, S, e->name, e->loc, &in);
  if (!ent) return NULL;
  int sel = e->sel;
  const char *sn = sel_names[sel];
  switch (ent->kind) {
    case ENT_DEF: {
      ldef *ld = &in->defs.v[ent->index];
      xnode *x = resolve_def(E, in, ld);
      if (!x) return NULL;
      if (sel == SEL_NONE) return x;
      if (sel == SEL_VD) return ddt(E, x, e->loc, e->name);
      diag_error(E->d, e->loc, "%s.%s: '%s' is a definition; write '%s'%s", sn, e->name, e->name, e->name,
                 sel == SEL_V ? "" : " (selectors apply to nodes, elements, signals and SYSVARs)");
      return NULL;
    }
    case ENT_PARAM:
      if (sel != SEL_NONE) {
        diag_error(E->d, e->loc, "%s.%s: '%s' is a parameter; write '%s'", sn, e->name, e->name, e->name);
        return NULL;
      }
      return x_num(p, in->pvals[ent->index]);
    case ENT_SYSVAR:
    case ENT_SIGNAL: {
      int var = ent->kind == ENT_SYSVAR ? E->m->sysvars.v[ent->index].var : E->m->signals.v[ent->index].var;
      int dvar = E->m->vars.v[var].deriv;
      if (sel == SEL_NONE || sel == SEL_V) return mvar(E, var);
      if (sel == SEL_VD) return mvar(E, dvar);
      diag_error(E->d, e->loc, "%s.%s: '%s' is a %s, which has no through variable", sn, e->name, e->name,
                 ent_names[ent->kind]);
      return NULL;
    }
    case ENT_NODE:
      if (sel == SEL_NONE || sel == SEL_V) return node_v(E, ent->index);
      if (sel == SEL_VD) return node_vd(E, ent->index);
      diag_error(E->d, e->loc, "%s.%s: '%s' is a node; through variables belong to elements (I.element)", sn,
                 e->name, e->name);
      return NULL;
    case ENT_TERM: {
      binding *b = &in->terms[ent->index];
      if (b->kind == TERM_NODE) {
        if (sel == SEL_NONE || sel == SEL_V) return node_v(E, b->index);
        if (sel == SEL_VD) return node_vd(E, b->index);
      } else if (b->kind == TERM_OUTPUT) {
        const m_signal *s = &E->m->signals.v[b->index];
        if (sel == SEL_NONE || sel == SEL_V) return mvar(E, s->var);
        if (sel == SEL_VD) return mvar(E, s->dvar);
      } else {
        if (!b->x) return NULL;
        if (sel == SEL_NONE || sel == SEL_V) return b->x;
        if (sel == SEL_VD) return ddt(E, b->x, e->loc, e->name);
      }
      diag_error(E->d, e->loc, "%s.%s: '%s' is a terminal; through variables belong to elements", sn, e->name, e->name);
      return NULL;
    }
    case ENT_ELEM: {
      m_elem *el = &E->m->elems.v[ent->index];
      if (sel != SEL_NONE) return elem_sel(E, ent->index, sel, e);
      if (is_block(el->type)) {
        diag_error(E->d, e->loc, "'%s' is a block; use its output '%s'", e->name, E->m->signals.v[el->out].name);
        return NULL;
      }
      if (el->type == EL_M) {
        diag_error(E->d, e->loc, "'%s' is a mutual inductance (M), which has no through variable", e->name);
        return NULL;
      }
      /* the bare-name rule of language.md 5.2: the through variable applied to the first node */
      return x_neg(p, mvar(E, el->i));
    }
    case ENT_INST:
      diag_error(E->d, e->loc, "'%s' is a submodel instance; name one of its parts ('%s.name')", e->name, e->name);
      return NULL;
    case ENT_UFN:
      diag_error(E->d, e->loc, "'%s' is a function; call it with an argument, e.g. '%s(time)'", e->name, e->name);
      return NULL;
  }
  return NULL;
}

static xnode *resolve_call(elab *E, scope *S, const ast_expr *e) {
  xpool *p = E->m->pool;
  entity *ent = strchr(e->name, '.') ? NULL : lookup_local(S, e->name);
  if (ent && ent->kind != ENT_UFN) {
    diag_error(E->d, e->loc, "'%s' is a %s, not a function", e->name, ent_names[ent->kind]);
    return NULL;
  }
  xnode *args[16];
  int nargs = e->nargs;
  if (ent) {
    if (nargs != 1) {
      diag_error(E->d, e->loc, "the function '%s' takes one argument, found %d", e->name, nargs);
      return NULL;
    }
    lufn *u = &S->ufns.v[ent->index];
    int idx = build_ufn(E, S, u);
    xnode *a = resolve(E, S, e->args[0]);
    if (idx < 0 || !a) return NULL;
    return x_ufn(p, idx, 0, a);
  }
  int fn = xfn_lookup(e->name);
  if (fn < 0) {
    const char *best = NULL;
    int bestd = 3;
    for (int i = 0; i < FN__COUNT; i++) {
      if (i == FN_DPULSE) continue;
      int d = str_edit_distance(e->name, xfn_table[i].name, 2);
      if (d < bestd) {
        bestd = d;
        best = xfn_table[i].name;
      }
    }
    for (int i = 0; i < S->ents.n; i++)
      if (S->ents.v[i].kind == ENT_UFN) {
        int d = str_edit_distance(e->name, S->ents.v[i].name, 2);
        if (d < bestd) {
          bestd = d;
          best = S->ents.v[i].name;
        }
      }
    if (best)
      diag_error(E->d, e->loc, "unknown function '%s'; did you mean '%s'?", e->name, best);
    else
      diag_error(E->d, e->loc, "unknown function '%s'", e->name);
    return NULL;
  }
  const xfn_info *fi = &xfn_table[fn];
  if (nargs < fi->min_args || (fi->max_args >= 0 && nargs > fi->max_args) || nargs > 16) {
    if (fi->min_args == fi->max_args)
      diag_error(E->d, e->loc, "%s() takes %d argument%s, found %d", fi->name, fi->min_args, fi->min_args == 1 ? "" : "s",
                 nargs);
    else
      diag_error(E->d, e->loc, "%s() takes at least %d argument%s, found %d", fi->name, fi->min_args,
                 fi->min_args == 1 ? "" : "s", nargs);
    return NULL;
  }
  int ok = 1;
  for (int i = 0; i < nargs; i++)
    if (!(args[i] = resolve(E, S, e->args[i]))) ok = 0;
  if (!ok) return NULL;
  if ((fn == FN_RND || fn == FN_GAUSS) && !(x_is_const(args[0]) && x_is_const(args[1]))) {
    diag_error(E->d, e->loc, "the hold time and seed of %s() are constant expressions", fi->name);
    return NULL;
  }
  return x_fn(p, (xfn)fn, nargs, args);
}

static xnode *resolve(elab *E, scope *S, const ast_expr *e) {
  xpool *p = E->m->pool;
  if (++E->depth > 2000) {
    E->depth--;
    diag_error(E->d, e->loc, "expression nested too deeply");
    return NULL;
  }
  xnode *r = NULL;
  switch (e->kind) {
    case AE_NUM: r = x_num(p, e->num); break;
    case AE_NAME: r = resolve_name(E, S, e); break;
    case AE_CALL: r = resolve_call(E, S, e); break;
    case AE_UNARY: {
      xnode *a = resolve(E, S, e->args[0]);
      if (!a) break;
      switch (e->op) {
        case OP_NEG: r = x_neg(p, a); break;
        case OP_PLUS: r = a; break;
        case OP_NOT: r = x_un(p, X_NOT, a); break;
        case OP_DDT: {
          arena tmp;
          arena_init(&tmp);
          r = ddt(E, a, e->loc, ast_expr_text(e->args[0], &tmp));
          arena_free(&tmp);
          break;
        }
      }
      break;
    }
    case AE_BINARY: {
      xnode *a = resolve(E, S, e->args[0]);
      xnode *b = resolve(E, S, e->args[1]);
      if (!a || !b) break;
      static const xkind map[] = {X_OR, X_AND, X_LT, X_LE, X_GT, X_GE, X_EQ, X_NE,
                                  X_ADD, X_SUB, X_MUL, X_DIV, X_POW};
      r = x_bin(p, map[e->op], a, b);
      break;
    }
  }
  E->depth--;
  return r;
}

/* A constant expression: numbers, parameters, pi. Reports and returns 0 otherwise. */
static int const_value(elab *E, scope *S, const ast_expr *e, const char *what, double *out) {
  int in_sys = E->in_system;
  E->in_system = 0;
  xnode *x = resolve(E, S, e);
  E->in_system = in_sys;
  if (!x) return 0;
  if (x->kind != X_NUM) {
    diag_error(E->d, e->loc, "%s must be a constant expression (numbers and parameters only)", what);
    return 0;
  }
  *out = x->num;
  if (!isfinite(*out)) {
    diag_error(E->d, e->loc, "%s evaluates to %g", what, *out);
    return 0;
  }
  return 1;
}

static int const_int(elab *E, scope *S, const ast_expr *e, const char *what, int lo, int hi, int *out) {
  double v;
  if (!const_value(E, S, e, what, &v)) return 0;
  if (v != floor(v) || v < lo || v > hi) {
    if (hi == 0x7fffffff)
      diag_error(E->d, e->loc, "%s must be a whole number of at least %d (found %g)", what, lo, v);
    else
      diag_error(E->d, e->loc, "%s must be a whole number from %d to %d (found %g)", what, lo, hi, v);
    return 0;
  }
  *out = (int)v;
  return 1;
}

/* ---- definitions --------------------------------------------------------------------------------- */

static int define_index(elab *E, const char *name) {
  for (int i = 0; i < E->o->ndefines; i++)
    if (str_ieq(E->o->define_names[i], name)) return i;
  return -1;
}

static void report_cycle(elab *E, ldef *ld) {
  int start = E->defstack.n - 1;
  while (start >= 0 && E->defstack.v[start] != ld) start--;
  if (start < 0) start = 0;
  strbuf b = {0};
  const ast_stmt *first = NULL;
  for (int i = start; i < E->defstack.n; i++) {
    const ast_stmt *st = E->defstack.v[i]->st;
    sb_printf(&b, "%s -> ", st->name.name);
    if (!first || st->name.loc.line < first->name.loc.line) first = st;
    E->defstack.v[i]->state = 2; /* one report per cycle */
    E->defstack.v[i]->x = NULL;
  }
  sb_puts(&b, ld->st->name.name);
  diag_error(E->d, first->name.loc,
             "the definitions %s form a cycle (write an implicit equation, 'lhs = rhs;' with SYSVAR, if it is intended)",
             sb_str(&b));
  sb_free(&b);
}

static xnode *resolve_def(elab *E, scope *S, ldef *ld) {
  if (ld->state == 2) return ld->x;
  if (ld->state == 1) {
    report_cycle(E, ld);
    return NULL;
  }
  ld->state = 1;
  vec_push(E->defstack, ld);
  vec_push(E->defstack_scope, S);
  int in_sys = E->in_system;
  E->in_system = 0; /* a definition's reads count when the definition is read */
  xnode *x = resolve(E, S, ld->st->value);
  E->in_system = in_sys;
  E->defstack.n--;
  E->defstack_scope.n--;
  if (ld->state == 2) return NULL; /* part of a reported cycle */
  ld->state = 2;
  ld->x = x;
  if (!x) return NULL;
  const ast_stmt *st = ld->st;
  int di = S == E->top ? define_index(E, st->name.name) : -1;
  if (x->kind == X_NUM) {
    m_param pr = {full_name(E, S, st->name.name), st->name.loc, x->num, S == E->top, 0, st->doc};
    if (di >= 0) {
      E->define_used[di] = 1;
      double v;
      ld->state = 1;
      vec_push(E->defstack, ld);
      int ok = E->define_exprs[di] && const_value(E, S, E->define_exprs[di], "a -D value", &v);
      E->defstack.n--;
      ld->state = 2;
      if (!ok) {
        ld->x = NULL;
        return NULL;
      }
      pr.value = v;
      pr.overridden = 1;
      x = ld->x = x_num(E->m->pool, v);
    }
    vec_push(E->m->params, pr);
    ld->param = E->m->params.n - 1;
    return x;
  }
  if (di >= 0) {
    E->define_used[di] = 1;
    diag_error(E->d, st->name.loc, "-D %s: '%s' is not a parameter (its value depends on time or on the system's unknowns)",
               st->name.name, st->name.name);
  }
  m_def df = {full_name(E, S, st->name.name), st->name.loc, x, 0, st->doc};
  df.var = new_var(E, MV_DEF, E->m->defs.n);
  vec_push(E->m->defs, df);
  ld->x = x_var(E->m->pool, df.var);
  return ld->x;
}

/* ---- user functions (language.md 3.3) -------------------------------------------------------- */

static int read_tab_file(elab *E, scope *S, const ast_stmt *st, dvec *xs, dvec *ys) {
  const char *base = st->file_loc.src ? st->file_loc.src->name : "";
  strbuf path = {0};
  const char *slash = strrchr(base, '/');
  if (st->file[0] != '/' && slash) sb_putn(&path, base, (size_t)(slash - base + 1));
  sb_puts(&path, st->file);
  (void)S;
  FILE *f = fopen(sb_str(&path), "r");
  if (!f) {
    diag_error(E->d, st->file_loc, "cannot read the table file '%s': %s", sb_str(&path), strerror(errno));
    sb_free(&path);
    return 0;
  }
  char line[4096];
  int lineno = 0, ok = 1, first = 1;
  while (fgets(line, sizeof line, f)) {
    lineno++;
    char *q = line;
    while (*q == ' ' || *q == '\t') q++;
    if (!*q || *q == '\n' || *q == '\r' || *q == '#') continue;
    for (char *c = q; *c; c++)
      if (*c == ',' || *c == ';' || *c == '\t') *c = ' ';
    char *end1, *end2;
    double a = strtod(q, &end1);
    double b = end1 != q ? strtod(end1, &end2) : 0;
    int numeric = end1 != q && end2 != end1;
    if (numeric) {
      while (*end2 == ' ' || *end2 == '\r' || *end2 == '\n') end2++;
      numeric = *end2 == 0;
    }
    if (!numeric) {
      if (first) {
        first = 0;
        continue; /* a header */
      }
      diag_error(E->d, st->file_loc, "%s:%d: a table line holds two numbers", sb_str(&path), lineno);
      ok = 0;
      break;
    }
    first = 0;
    vec_push(*xs, a);
    vec_push(*ys, b);
  }
  fclose(f);
  if (ok && xs->n == 0) {
    diag_error(E->d, st->file_loc, "the table file '%s' holds no points", sb_str(&path));
    ok = 0;
  }
  sb_free(&path);
  return ok;
}

static int build_ufn(elab *E, scope *S, lufn *u) {
  if (u->state == 2) return u->index;
  if (u->state == 1) {
    diag_error(E->d, u->st->name.loc, "the function '%s' is defined in terms of itself", u->st->name.name);
    u->state = 2;
    u->index = -1;
    return -1;
  }
  u->state = 1;
  const ast_stmt *st = u->st;
  xufn f;
  memset(&f, 0, sizeof f);
  f.name = st->name.name;
  dvec xs = {0}, ys = {0};
  int ok = 1;
  if (st->uf_kind == UF_TAB) {
    f.kind = UFN_TAB;
    if (st->file) {
      ok = read_tab_file(E, S, st, &xs, &ys);
    } else {
      if (st->ndata < 2 || st->ndata % 2) {
        diag_error(E->d, st->name.loc, "a /TAB/ function takes pairs 'x1, y1, x2, y2, ...' (found %d value%s)",
                   st->ndata, st->ndata == 1 ? "" : "s");
        ok = 0;
      }
      for (int i = 0; ok && i + 1 < st->ndata; i += 2) {
        double xv, yv;
        if (!const_value(E, S, st->data[i].value, "a table abscissa", &xv) ||
            !const_value(E, S, st->data[i + 1].value, "a table ordinate", &yv)) {
          ok = 0;
          break;
        }
        vec_push(xs, xv);
        vec_push(ys, yv);
      }
    }
    for (int i = 1; ok && i < xs.n; i++)
      if (xs.v[i] < xs.v[i - 1]) {
        mp_loc l = st->file ? st->file_loc : st->data[2 * i].loc;
        diag_error(E->d, l, "the abscissas of the table '%s' decrease (%g after %g); they must not decrease",
                   st->name.name, xs.v[i], xs.v[i - 1]);
        ok = 0;
      }
    f.n = xs.n;
    f.x = xs.v;
    f.y = ys.v;
  } else if (st->uf_kind == UF_POL) {
    f.kind = UFN_POL;
    if (st->ndata < 1) {
      diag_error(E->d, st->name.loc, "a /POL/ function needs at least one coefficient");
      ok = 0;
    }
    for (int i = 0; ok && i < st->ndata; i++) {
      double c;
      if (!const_value(E, S, st->data[i].value, "a polynomial coefficient", &c)) ok = 0;
      else vec_push(xs, c);
    }
    f.n = xs.n;
    f.c = xs.v;
  } else {
    f.kind = UFN_LIN;
    static const char *keys[] = {"A", "B", "L", "U", "SL", "SU"};
    double vals[6] = {0, 1, -INFINITY, INFINITY, 0, 0};
    int set[6] = {0};
    for (int i = 0; i < st->ndata; i++) {
      int k = -1;
      for (int j = 0; j < 6; j++)
        if (str_ieq(st->data[i].key, keys[j])) k = j;
      if (k < 0) {
        diag_error(E->d, st->data[i].loc, "unknown key '%s' of a /LIN/ function (keys: A, B, L, U, SL, SU)",
                   st->data[i].key);
        ok = 0;
        continue;
      }
      if (set[k]) {
        diag_error(E->d, st->data[i].loc, "the key '%s' is given twice", keys[k]);
        ok = 0;
        continue;
      }
      set[k] = 1;
      if (!const_value(E, S, st->data[i].value, "a /LIN/ value", &vals[k])) ok = 0;
    }
    if (!set[4]) vals[4] = vals[1];
    if (!set[5]) vals[5] = vals[1];
    if (ok && vals[2] > vals[3]) {
      diag_error(E->d, st->name.loc, "the /LIN/ function '%s' has L = %g above U = %g", st->name.name, vals[2], vals[3]);
      ok = 0;
    }
    f.a = vals[0];
    f.b = vals[1];
    f.l = vals[2];
    f.u = vals[3];
    f.sl = vals[4];
    f.su = vals[5];
  }
  u->index = ok ? xpool_add_ufn(E->m->pool, &f) : -1;
  if (ok) E->m->nufns++;
  vec_free(xs);
  vec_free(ys);
  u->state = 2;
  return u->index;
}

/* ---- pass 1: declarations ----------------------------------------------------------------------- */

static void expected_poles(int type, int *pairs, int *single) {
  *single = 0;
  if (is_block(type)) {
    *pairs = 1;
    *single = 1;
  } else if (type == EL_M) {
    *pairs = 2;
    *single = 1;
  } else if (is_four_pole(type)) {
    *pairs = 2;
  } else {
    *pairs = 1;
  }
}

static void declare_element(elab *E, scope *S, const ast_stmt *st) {
  int pairs, single;
  expected_poles(st->el_type, &pairs, &single);
  const char *tn = el_type_names[st->el_type];
  if (st->npoles != pairs) {
    if (is_block(st->el_type))
      diag_error(E->d, st->poles[0].a.loc, "a %s block has one pole, its output signal", tn);
    else if (st->el_type == EL_M)
      diag_error(E->d, st->poles[0].a.loc, "a mutual inductance is written 'name > M L1, L2 = m;'");
    else if (pairs == 2)
      diag_error(E->d, st->poles[0].a.loc, "a %s element has two pole pairs, 'a-b, c-d' (found %d)", tn, st->npoles);
    else
      diag_error(E->d, st->poles[1].a.loc, "a %s element has one pole pair ('a' or 'a-b'), found %d", tn, st->npoles);
    return;
  }
  if (single)
    for (int i = 0; i < st->npoles; i++)
      if (st->poles[i].b.name) {
        diag_error(E->d, st->poles[i].b.loc, "%s", is_block(st->el_type) ? "a block's pole is its output signal, one name"
                                                                         : "the poles of M are the names of two L elements");
        return;
      }
  if (st->el_type == EL_BT && (!st->value || st->nden == 0)) return;
  m_elem el;
  memset(&el, 0, sizeof el);
  el.name = full_name(E, S, st->name.name);
  el.loc = st->name.loc;
  el.type = st->el_type;
  el.l1 = el.l2 = el.out = el.i = el.id = el.i2 = el.id2 = -1;
  el.doc = st->doc;
  int ei = E->m->elems.n;
  if (is_physical(st->el_type)) {
    for (int p = 0; p < st->npoles; p++) {
      el.n[2 * p] = declare_node(E, S, &st->poles[p].a);
      el.n[2 * p + 1] = st->poles[p].b.name ? declare_node(E, S, &st->poles[p].b) : 0;
      if (el.n[2 * p] < 0 || el.n[2 * p + 1] < 0) return;
    }
    if (el.n[0] == el.n[1] && !(is_four_pole(st->el_type)))
      diag_warning(E->d, st->poles[0].a.loc, "both poles of '%s' are the same node: the element is shorted",
                   st->name.name);
    el.i = new_var_pair(E, MV_ELEM_I, MV_ELEM_ID, ei, &el.id);
    if (is_four_pole(st->el_type)) el.i2 = new_var_pair(E, MV_ELEM_I2, MV_ELEM_ID2, ei, &el.id2);
  }
  vec_push(E->m->elems, el);
  if (is_block(st->el_type)) {
    int sig = declare_signal(E, S, &st->poles[0].a, ei);
    if (sig < 0) {
      E->m->elems.n--;
      return;
    }
    E->m->elems.v[ei].out = sig;
    /* the caller's documentation of a call's output wins over the body's */
    m_signal *sg = &E->m->signals.v[sig];
    if (!sg->doc.unit && !sg->doc.text) sg->doc = st->doc;
  }
  if (declare(E, S, st->name.name, ENT_ELEM, ei, st->name.loc) < 0) return;
  vec_push(S->elems, st);
  vec_push(S->elem_index, ei);
}

static void declare_call(elab *E, scope *S, const ast_stmt *st) {
  const ast_file *wf = NULL;
  const ast_submodel *sub = find_submodel(E, st->sub.name, S->file, st->sub.loc, &wf, 1);
  int inst = declare(E, S, st->name.name, ENT_INST, S->children.n, st->name.loc);
  if (inst < 0) return;
  vec_push(S->children, NULL);
  if (!sub) return;
  subinfo *si = classify(E, sub, wf);
  if (si->state != 2) return; /* its errors are reported */
  if (st->nactuals > sub->nterms) {
    strbuf b = {0};
    for (int i = 0; i < sub->nterms; i++) sb_printf(&b, "%s%s", i ? ", " : "", sub->terms[i].name);
    diag_error(E->d, st->actuals[sub->nterms]->loc, "extra actual: the submodel '%s' has %d terminal%s (%s)",
               sub->name.name, sub->nterms, sub->nterms == 1 ? "" : "s", sub->nterms ? sb_str(&b) : "none");
    sb_free(&b);
    return;
  }
  if (st->nactuals < sub->nterms) {
    diag_error(E->d, st->nactuals ? st->actuals[st->nactuals - 1]->loc : st->sub.loc,
               "missing actual for the terminal '%s' of the submodel '%s' (it has %d terminal%s, the call gives %d)",
               sub->terms[st->nactuals].name, sub->name.name, sub->nterms, sub->nterms == 1 ? "" : "s", st->nactuals);
    return;
  }
  pending_call pc = {st, sub, wf, si->kinds, xcalloc((size_t)(sub->nterms ? sub->nterms : 1), sizeof(int)),
                     S->children.n - 1, 0};
  int ok = 1;
  for (int i = 0; i < sub->nterms; i++) {
    const ast_expr *a = st->actuals[i];
    pc.actual_index[i] = -1;
    if (si->kinds[i] == TERM_INPUT) continue;
    int is_name = (a->kind == AE_NAME && a->sel == SEL_NONE) || (a->kind == AE_NUM && a->digits);
    if (!is_name) {
      diag_error(E->d, a->loc, "the terminal '%s' of '%s' is a %s, so its actual must be a name, not an expression",
                 sub->terms[i].name, sub->name.name, si->kinds[i] == TERM_NODE ? "node" : "output signal");
      ok = 0;
      continue;
    }
    ast_name n;
    n.loc = a->loc;
    n.name = a->kind == AE_NAME ? a->name : arena_strndup(E->a, a->loc.src->text + a->beg, (size_t)(a->end - a->beg));
    if (si->kinds[i] == TERM_NODE) {
      pc.actual_index[i] = declare_node(E, S, &n);
    } else {
      if (a->kind == AE_NUM) {
        diag_error(E->d, a->loc, "an output signal is named with an identifier");
        ok = 0;
        continue;
      }
      pc.actual_index[i] = declare_signal(E, S, &n, -1);
      if (pc.actual_index[i] >= 0 && st->actual_docs[i].unit)
        E->m->signals.v[pc.actual_index[i]].doc = st->actual_docs[i];
    }
    if (pc.actual_index[i] < 0) ok = 0;
  }
  if (!ok) {
    free(pc.actual_index);
    return;
  }
  vec_push(S->calls, pc);
}

static void declare_scope(elab *E, scope *S, const ast_stmt *const *body, int n) {
  /* SYSVARs first: they turn `x = ...` into an equation anywhere in the scope */
  for (int i = 0; i < n; i++) {
    const ast_stmt *st = body[i];
    if (st->kind != ST_SYSVAR) continue;
    if (!S->nsysvars) S->sysvar_loc = st->loc;
    for (int k = 0; k < st->nnames; k++) {
      const ast_name *nm = &st->names[k];
      m_sysvar sv = {full_name(E, S, nm->name), nm->loc, 0, 0};
      int idx = E->m->sysvars.n;
      sv.var = new_var_pair(E, MV_SYSVAR, MV_SYSVAR_D, idx, &sv.dvar);
      vec_push(E->m->sysvars, sv);
      if (declare(E, S, nm->name, ENT_SYSVAR, idx, nm->loc) >= 0) S->nsysvars++;
    }
  }
  for (int i = 0; i < n && !diag_full(E->d); i++) {
    const ast_stmt *st = body[i];
    switch (st->kind) {
      case ST_DEF: {
        entity *e = lookup_local(S, st->name.name);
        if (e && e->kind == ENT_SYSVAR) {
          vec_push(S->eqs, st);
          break;
        }
        if (is_builtin_name(st->name.name)) {
          diag_error(E->d, st->name.loc, "'%s' is a built-in function; a definition cannot take its name", st->name.name);
          break;
        }
        ldef ld = {st, 0, NULL, -1};
        if (declare(E, S, st->name.name, ENT_DEF, S->defs.n, st->name.loc) >= 0) vec_push(S->defs, ld);
        break;
      }
      case ST_UFUNC: {
        if (is_builtin_name(st->name.name)) {
          diag_error(E->d, st->name.loc, "'%s' is a built-in function; a user function cannot take its name",
                     st->name.name);
          break;
        }
        lufn u = {st, 0, -1};
        if (declare(E, S, st->name.name, ENT_UFN, S->ufns.n, st->name.loc) >= 0) vec_push(S->ufns, u);
        break;
      }
      case ST_ELEM: declare_element(E, S, st); break;
      case ST_CALL: declare_call(E, S, st); break;
      case ST_EQ: vec_push(S->eqs, st); break;
      case ST_SYSVAR: break;
    }
  }
}

/* ---- pass 2: resolution ------------------------------------------------------------------------- */


static void resolve_element(elab *E, scope *S, const ast_stmt *st, int ei) {
  m_elem *el = &E->m->elems.v[ei];
  if (el->type == EL_M) {
    for (int k = 0; k < 2; k++) {
      scope *in = NULL;
      entity *e = lookup(E, S, st->poles[k].a.name, st->poles[k].a.loc, &in);
      if (!e) return;
      if (e->kind != ENT_ELEM || E->m->elems.v[e->index].type != EL_L) {
        diag_error(E->d, st->poles[k].a.loc, "'%s' is not an L element; M couples two inductors", st->poles[k].a.name);
        return;
      }
      if (k == 0) el->l1 = e->index;
      else el->l2 = e->index;
    }
    if (el->l1 == el->l2) {
      diag_error(E->d, st->poles[1].a.loc, "M couples two different L elements");
      return;
    }
  }
  if (el->type == EL_N) return;
  if (!st->value) return;
  E->in_system = 1;
  xnode *v = resolve(E, S, st->value);
  E->in_system = 0;
  el = &E->m->elems.v[ei];
  el->value = v;
  if (el->type == EL_BT) {
    double *num = arena_alloc(E->a, sizeof(double) * (size_t)st->nnum);
    double *den = arena_alloc(E->a, sizeof(double) * (size_t)st->nden);
    int ok = 1;
    for (int i = 0; i < st->nnum; i++) ok &= const_value(E, S, st->num[i], "a BT numerator coefficient", &num[i]);
    for (int i = 0; i < st->nden; i++) ok &= const_value(E, S, st->den[i], "a BT denominator coefficient", &den[i]);
    if (!ok) return;
    int m = st->nnum - 1, n = st->nden - 1;
    while (m > 0 && num[m] == 0) m--;
    if (den[n] == 0) {
      diag_error(E->d, st->den[n]->loc, "the highest denominator coefficient of a BT block must not be 0");
      return;
    }
    if (m > n) {
      diag_error(E->d, st->num[0]->loc, "a BT block needs a numerator degree (%d) no higher than the denominator's (%d)",
                 m, n);
      return;
    }
    el = &E->m->elems.v[ei];
    el->num = num;
    el->den = den;
    el->nnum = st->nnum;
    el->nden = st->nden;
  }
}

static void resolve_scope(elab *E, scope *S) {
  for (int i = 0; i < S->defs.n; i++) resolve_def(E, S, &S->defs.v[i]);
  for (int i = 0; i < S->ufns.n; i++) build_ufn(E, S, &S->ufns.v[i]);
  for (int i = 0; i < S->elems.n; i++) resolve_element(E, S, S->elems.v[i], S->elem_index.v[i]);
  for (int i = 0; i < S->eqs.n; i++) {
    const ast_stmt *st = S->eqs.v[i];
    E->in_system = 1;
    xnode *l = st->lhs ? resolve(E, S, st->lhs) : resolve_name(E, S, &(ast_expr){.kind = AE_NAME, .loc = st->name.loc, .name = st->name.name});
    xnode *r = resolve(E, S, st->value);
    E->in_system = 0;
    if (l && r) {
      m_eq q = {x_sub(E->m->pool, l, r), st->loc};
      vec_push(E->m->eqs, q);
    }
  }
  if (S->nsysvars != S->eqs.n && (S->nsysvars || S->eqs.n)) {
    mp_loc l = S->nsysvars ? S->sysvar_loc : S->eqs.v[0]->loc;
    diag_error(E->d, l, "%d SYSVAR unknown%s but %d equation%s in %s: the counts must match", S->nsysvars,
               S->nsysvars == 1 ? "" : "s", S->eqs.n, S->eqs.n == 1 ? "" : "s",
               S->sub ? S->sub->name.name : "the system");
  }
  for (int i = 0; i < S->calls.n && !diag_full(E->d); i++) instantiate(E, S, &S->calls.v[i]);
}

static void instantiate(elab *E, scope *S, pending_call *pc) {
  if (pc->started) return;
  pc->started = 1;
  const ast_submodel *sub = pc->sub;
  const ast_stmt *st = pc->st;
  for (int i = 0; i < E->stack.n; i++)
    if (E->stack.v[i] == sub) {
      strbuf b = {0};
      for (int k = i; k < E->stack.n; k++) sb_printf(&b, "%s -> ", E->stack.v[k]->name.name);
      sb_puts(&b, sub->name.name);
      diag_error(E->d, st->sub.loc, "recursive submodel: %s", sb_str(&b));
      sb_free(&b);
      return;
    }
  if (E->stack.n > 100) {
    diag_error(E->d, st->sub.loc, "submodels nested more than 100 deep");
    return;
  }
  /* parameters, in the caller's scope */
  double *pv = xcalloc((size_t)(sub->nparams ? sub->nparams : 1), sizeof(double));
  int *given = xcalloc((size_t)(sub->nparams ? sub->nparams : 1), sizeof(int));
  int ok = 1, npos = 0;
  for (int i = 0; i < st->nparams; i++) {
    const ast_keyval *kv = &st->params[i];
    int k = -1;
    if (!kv->key) {
      k = npos++;
      if (k >= sub->nparams) {
        diag_error(E->d, kv->loc, "extra parameter: the submodel '%s' has %d parameter%s", sub->name.name,
                   sub->nparams, sub->nparams == 1 ? "" : "s");
        ok = 0;
        break;
      }
    } else {
      for (int j = 0; j < sub->nparams; j++)
        if (str_ieq(sub->params[j].name.name, kv->key)) k = j;
      if (k < 0) {
        strbuf b = {0};
        for (int j = 0; j < sub->nparams; j++) sb_printf(&b, "%s%s", j ? ", " : "", sub->params[j].name.name);
        diag_error(E->d, kv->loc, "the submodel '%s' has no parameter '%s' (its parameters: %s)", sub->name.name,
                   kv->key, sub->nparams ? sb_str(&b) : "none");
        sb_free(&b);
        ok = 0;
        continue;
      }
      if (given[k]) {
        diag_error(E->d, kv->loc, "the parameter '%s' is given twice", kv->key);
        ok = 0;
        continue;
      }
    }
    given[k] = 1;
    if (!const_value(E, S, kv->value, "a submodel parameter", &pv[k])) ok = 0;
  }
  /* bind input terminals in the caller's scope */
  binding *terms = xcalloc((size_t)(sub->nterms ? sub->nterms : 1), sizeof(binding));
  for (int i = 0; i < sub->nterms; i++) {
    terms[i].kind = pc->kinds[i];
    terms[i].index = pc->actual_index[i];
    if (pc->kinds[i] == TERM_INPUT) {
      E->in_system = 1;
      terms[i].x = resolve(E, S, st->actuals[i]);
      E->in_system = 0;
      if (!terms[i].x) ok = 0;
    }
  }
  scope *C = xcalloc(1, sizeof *C);
  C->parent = S;
  C->prefix = arena_printf(E->a, "%s%s.", S->prefix, st->name.name);
  C->file = pc->file;
  C->sub = sub;
  C->terms = terms;
  C->pvals = pv;
  S->children.v[pc->inst] = C;
  E->m->ninstances++;
  for (int i = 0; i < sub->nterms; i++) declare(E, C, sub->terms[i].name, ENT_TERM, i, sub->terms[i].loc);
  /* defaults, in the body's scope: a default may use earlier parameters */
  for (int k = 0; k < sub->nparams; k++) {
    const ast_param *pp = &sub->params[k];
    if (declare(E, C, pp->name.name, ENT_PARAM, k, pp->name.loc) < 0) ok = 0;
    if (!given[k]) {
      if (!pp->dflt) {
        diag_error(E->d, st->name.loc, "the call of '%s' must give the parameter '%s' (it has no default)",
                   sub->name.name, pp->name.name);
        ok = 0;
      } else if (!const_value(E, C, pp->dflt, "a parameter default", &pv[k])) {
        ok = 0;
      }
    }
    m_param pr = {arena_printf(E->a, "%s%s", C->prefix, pp->name.name), pp->name.loc, pv[k], 0, 0, pp->doc};
    vec_push(E->m->params, pr);
  }
  free(given);
  if (!ok) return;
  vec_push(E->stack, sub);
  declare_scope(E, C, (const ast_stmt *const *)sub->body.v, sub->body.n);
  resolve_scope(E, C);
  E->stack.n--;
}

/* ---- analysis sections ---------------------------------------------------------------------------- */

static const char *item_unit(elab *E, const ast_expr *e, const ast_doc *doc) {
  if (doc && doc->unit) return doc->unit;
  if (e->kind != AE_NAME || e->sel != SEL_NONE) return NULL;
  entity *ent = strchr(e->name, '.') ? NULL : lookup_local(E->top, e->name);
  if (!ent) return NULL;
  if (ent->kind == ENT_DEF) {
    const ldef *ld = &E->top->defs.v[ent->index];
    return ld->st->doc.unit;
  }
  if (ent->kind == ENT_SIGNAL) return E->m->signals.v[ent->index].doc.unit;
  return NULL;
}

static void add_items(elab *E, const ast_astmt *s, void *vecp) {
  VEC(m_item) *v = vecp;
  for (int i = 0; i < s->nitems; i++) {
    xnode *x = resolve(E, E->top, s->items[i]);
    if (!x) continue;
    m_item it = {ast_expr_text(s->items[i], E->a), item_unit(E, s->items[i], &s->item_docs[i]), x, s->items[i]->loc};
    vec_push(*v, it);
  }
}

/* A top-level parameter named by a sweep. -1 after an error. */
static int sweep_param(elab *E, const ast_name *n) {
  entity *e = lookup_local(E->top, n->name);
  if (!e) {
    strbuf b = {0};
    suggest(E, E->top, n->name, &b);
    diag_error(E->d, n->loc, "undefined parameter '%s'%s", n->name, sb_str(&b));
    sb_free(&b);
    return -1;
  }
  if (e->kind != ENT_DEF || E->top->defs.v[e->index].param < 0) {
    diag_error(E->d, n->loc, "'%s' is a %s; only a parameter (a constant definition) can be swept", n->name,
               e->kind == ENT_DEF ? "variable definition" : ent_names[e->kind]);
    return -1;
  }
  return E->top->defs.v[e->index].param;
}

static int one_c_to_ref(elab *E, int node) {
  int found = -1, count = 0;
  for (int i = 0; i < E->m->elems.n; i++) {
    const m_elem *el = &E->m->elems.v[i];
    if (el->type == EL_C && ((el->n[0] == node && el->n[1] == 0) || (el->n[1] == node && el->n[0] == 0))) {
      found = i;
      count++;
    }
  }
  return count == 1 ? found : -(count + 1);
}

static void add_ic(elab *E, m_section *sec, const ast_expr *t, const ast_expr *val) {
  m_ic ic = {0, -1, 0, t->loc};
  if (!const_value(E, E->top, val, "an initial value", &ic.value)) return;
  scope *in = NULL;
  if (t->sel != SEL_NONE && t->sel != SEL_V && t->sel != SEL_I) {
    diag_error(E->d, t->loc, "IC sets a state: V.c of a C, I.l of an L, a BI output or a SYSVAR (found %s.%s)",
               sel_names[t->sel], t->name);
    return;
  }
  entity *e = lookup(E, E->top, t->name, t->loc, &in);
  if (!e) return;
  const char *nm = t->name;
  if (e->kind == ENT_ELEM) {
    const m_elem *el = &E->m->elems.v[e->index];
    if (t->sel == SEL_V && el->type == EL_C) {
      ic.kind = IC_CAP_V;
      ic.index = e->index;
    } else if (t->sel == SEL_I && el->type == EL_L) {
      ic.kind = IC_IND_I;
      ic.index = e->index;
    } else if (is_block(el->type) && el->type == EL_BI && t->sel != SEL_I) {
      ic.kind = IC_VAR;
      ic.index = E->m->signals.v[el->out].var;
    } else {
      diag_error(E->d, t->loc, "IC %s%s%s: '%s' is a %s element, whose %s is not a state (states: V.c of a C, "
                 "I.l of an L, a BI output, a SYSVAR whose derivative appears)",
                 t->sel ? sel_names[t->sel] : "", t->sel ? "." : "", nm, nm, el_type_names[el->type],
                 t->sel == SEL_I ? "through variable" : t->sel == SEL_V ? "across variable" : "bare name");
      return;
    }
  } else if (e->kind == ENT_NODE && t->sel != SEL_I) {
    int c = one_c_to_ref(E, e->index);
    if (c < 0) {
      diag_error(E->d, t->loc, "IC %s: the node '%s' stands for the V of a C only when exactly one C joins it to the "
                 "reference (found %d); name the element: IC V.mass = ...", nm, nm, -c - 1);
      return;
    }
    ic.kind = IC_CAP_V;
    ic.index = c;
  } else if (e->kind == ENT_SIGNAL && t->sel != SEL_I) {
    const m_signal *s = &E->m->signals.v[e->index];
    if (s->elem < 0 || E->m->elems.v[s->elem].type != EL_BI) {
      diag_error(E->d, t->loc, "IC %s: the signal '%s' is not the output of an integrator (BI), so it is not a state", nm, nm);
      return;
    }
    ic.kind = IC_VAR;
    ic.index = s->var;
  } else if (e->kind == ENT_SYSVAR && t->sel != SEL_I) {
    const m_sysvar *sv = &E->m->sysvars.v[e->index];
    if (!E->m->vars.v[sv->dvar].used) {
      diag_error(E->d, t->loc, "IC %s: the SYSVAR '%s' is not a state (no equation reads VD.%s)", nm, nm, nm);
      return;
    }
    ic.kind = IC_VAR;
    ic.index = sv->var;
  } else {
    diag_error(E->d, t->loc, "IC %s: '%s' is a %s, not a state (states: V.c of a C, I.l of an L, a BI output, a SYSVAR)",
               nm, nm, ent_names[e->kind]);
    return;
  }
  for (int i = 0; i < sec->ic.n; i++)
    if (sec->ic.v[i].kind == ic.kind && sec->ic.v[i].index == ic.index) {
      diag_error(E->d, t->loc, "IC sets '%s' twice", nm);
      return;
    }
  vec_push(sec->ic, ic);
}

static void range3(elab *E, const ast_astmt *s, double *a, double *b, int *n, const char *what) {
  const_value(E, E->top, s->exprs[0], what, a);
  const_value(E, E->top, s->exprs[1], what, b);
  if (s->nexprs > 2) const_int(E, E->top, s->exprs[2], "the number of points", 1, 100000000, n);
}

static void elab_section(elab *E, const ast_section *as) {
  m_section sec;
  memset(&sec, 0, sizeof sec);
  sec.kind = as->kind;
  sec.index = as->index;
  sec.loc = as->loc;
  sec.sweep_param = -1;
  sec.input = -1;
  sec.dc_param = -1;
  int seen[AN__COUNT] = {0};
  for (int i = 0; i < as->stmts.n; i++) {
    const ast_astmt *s = as->stmts.v[i];
    if (seen[s->kind] && s->kind != AN_IC && s->kind != AN_PRINT && s->kind != AN_OPT && s->kind != AN_OUTPUT) {
      diag_error(E->d, s->loc, "a second %s statement in this section", an_kind_names[s->kind]);
      continue;
    }
    seen[s->kind]++;
    switch (s->kind) {
      case AN_DC:
        sec.dc = 1;
        if (s->name.name) {
          sec.dc_sweep = 1;
          sec.dc_param = sweep_param(E, &s->name);
          sec.dc_n = 50;
          range3(E, s, &sec.dc_from, &sec.dc_to, &sec.dc_n, "a DC sweep bound");
        }
        break;
      case AN_TR:
        sec.tr = 1;
        if (const_value(E, E->top, s->exprs[0], "the start time", &sec.t0) &&
            const_value(E, E->top, s->exprs[1], "the final time", &sec.tf) && !(sec.tf > sec.t0))
          diag_error(E->d, s->exprs[1]->loc, "the final time (%g) must be after the start time (%g)", sec.tf, sec.t0);
        break;
      case AN_IC:
        for (int k = 0; k < s->nitems && k < s->nexprs; k++) add_ic(E, &sec, s->items[k], s->exprs[k]);
        break;
      case AN_PRINT:
        sec.has_print = 1;
        if (s->count) const_int(E, E->top, s->count, "the PRINT count", 1, 100000000, &sec.print_n);
        add_items(E, s, &sec.print);
        break;
      case AN_SWEEP:
        sec.sweep_param = sweep_param(E, &s->name);
        if (s->lin) {
          double a = 0, b = 0;
          int n = 0;
          if (const_value(E, E->top, s->exprs[0], "a SWEEP bound", &a) &&
              const_value(E, E->top, s->exprs[1], "a SWEEP bound", &b) &&
              const_int(E, E->top, s->exprs[2], "the SWEEP count", 2, 1000000, &n))
            for (int k = 0; k < n; k++) vec_push(sec.sweep_values, a + (b - a) * k / (n - 1));
        } else {
          for (int k = 0; k < s->nexprs; k++) {
            double v;
            if (const_value(E, E->top, s->exprs[k], "a SWEEP value", &v)) vec_push(sec.sweep_values, v);
          }
        }
        break;
      case AN_FOURIER:
        if (const_value(E, E->top, s->exprs[0], "the FOURIER period", &sec.fourier_T) && !(sec.fourier_T > 0))
          diag_error(E->d, s->exprs[0]->loc, "the FOURIER period must be positive (found %g)", sec.fourier_T);
        const_int(E, E->top, s->exprs[1], "the number of harmonics", 1, 100000, &sec.fourier_n);
        add_items(E, s, &sec.fourier);
        break;
      case AN_OPT:
        for (int k = 0; k < s->nexprs; k++) {
          int o = -1;
          for (int j = 0; j < OPT__COUNT; j++)
            if (str_ieq(s->keys[k].name, opt_names[j])) o = j;
          if (o < 0) {
            diag_error(E->d, s->keys[k].loc, "unknown option '%s' (options: rtol, atol, hmax, hmin, h0, maxord, maxsteps)",
                       s->keys[k].name);
            continue;
          }
          int iv;
          if (o == OPT_MAXORD) {
            if (const_int(E, E->top, s->exprs[k], "maxord", 1, 5, &iv)) sec.opt[o] = iv;
            else continue;
          } else if (o == OPT_MAXSTEPS) {
            if (const_int(E, E->top, s->exprs[k], "maxsteps", 1, 0x7fffffff, &iv)) sec.opt[o] = iv;
            else continue;
          } else {
            double v;
            if (!const_value(E, E->top, s->exprs[k], opt_names[o], &v)) continue;
            if (!(v > 0)) {
              diag_error(E->d, s->exprs[k]->loc, "%s must be positive (found %g)", opt_names[o], v);
              continue;
            }
            sec.opt[o] = v;
          }
          sec.opt_set[o] = 1;
        }
        break;
      case AN_INPUT: {
        scope *in = NULL;
        entity *e = lookup(E, E->top, s->name.name, s->name.loc, &in);
        if (!e) break;
        if (e->kind != ENT_ELEM || (E->m->elems.v[e->index].type != EL_E && E->m->elems.v[e->index].type != EL_J)) {
          diag_error(E->d, s->name.loc, "INPUT names a source (an E or J element); '%s' is a %s", s->name.name,
                     e->kind == ENT_ELEM ? el_type_names[E->m->elems.v[e->index].type] : ent_names[e->kind]);
          break;
        }
        sec.input = e->index;
        break;
      }
      case AN_OUTPUT: add_items(E, s, &sec.outputs); break;
      case AN_AC:
      case AN_FRE:
        sec.has_range = 1;
        sec.lin = s->lin;
        range3(E, s, &sec.f1, &sec.f2, &sec.npoints, "a frequency");
        if (!s->lin && !(sec.f1 > 0))
          diag_error(E->d, s->exprs[0]->loc, "a logarithmic sweep starts above 0 Hz (found %g); use %s LIN", sec.f1,
                     an_kind_names[s->kind]);
        else if (!(sec.f2 > sec.f1))
          diag_error(E->d, s->exprs[1]->loc, "the final frequency (%g) must be above the first (%g)", sec.f2, sec.f1);
        break;
      case AN_TRA:
        sec.has_range = 1;
        range3(E, s, &sec.t0, &sec.tf, &sec.npoints, "a time");
        if (!(sec.tf > sec.t0))
          diag_error(E->d, s->exprs[1]->loc, "the final time (%g) must be after the start time (%g)", sec.tf, sec.t0);
        break;
      case AN_STEP: sec.impulse = 0; break;
      case AN_IMPULSE: sec.impulse = 1; break;
      case AN_PZ: sec.has_range = 1; break;
    }
  }
  if (seen[AN_STEP] && seen[AN_IMPULSE]) diag_error(E->d, as->loc, "a *TRA section asks for STEP or IMPULSE, not both");
  static const int need[] = {-1, AN_TR, AN_AC, AN_PZ, AN_TRA, AN_FRE};
  if (as->kind == SEC_TR && !sec.dc && !sec.tr)
    diag_error(E->d, as->loc, "the *TR section has neither 'DC;' nor 'TR t0 tf;', so it computes nothing");
  else if (as->kind != SEC_TR && !seen[need[as->kind]])
    diag_error(E->d, as->loc, "the *%s section has no '%s ...;' statement", sec_names[as->kind], an_kind_names[need[as->kind]]);
  if (sec.fourier_n && !sec.tr) diag_error(E->d, as->loc, "FOURIER needs a transient analysis 'TR t0 tf;' in its section");
  if (sec.fourier_n && sec.tr && sec.fourier_T > (sec.tf - sec.t0) * (1 + 1e-12))
    diag_error(E->d, as->loc, "the FOURIER period (%g) is longer than the transient (%g)", sec.fourier_T, sec.tf - sec.t0);
  vec_push(E->m->sections, sec);
}

/* ---- entry ------------------------------------------------------------------------------------- */

static void check_unused_defines(elab *E) {
  for (int i = 0; i < E->o->ndefines; i++) {
    if (E->define_used[i]) continue;
    entity *e = lookup_local(E->top, E->o->define_names[i]);
    mp_loc l = {NULL, 0, 0};
    if (e)
      diag_error(E->d, l, "-D %s: '%s' is a %s of the model, not a parameter", E->o->define_names[i],
                 E->o->define_names[i], ent_names[e->kind]);
    else {
      strbuf b = {0};
      suggest(E, E->top, E->o->define_names[i], &b);
      diag_error(E->d, l, "-D %s: the model has no parameter '%s'%s", E->o->define_names[i], E->o->define_names[i],
                 sb_str(&b));
      sb_free(&b);
    }
  }
}

mp_model *elab_model(const ast_file *f, const elab_opts *o, mp_diags *d) {
  elab E;
  memset(&E, 0, sizeof E);
  mp_model *m = xcalloc(1, sizeof *m);
  arena_init(&m->arena);
  m->pool = xpool_new();
  E.m = m;
  E.d = d;
  E.o = o;
  E.file = f;
  E.a = &m->arena;
  m->title = f->title ? arena_strdup(&m->arena, f->title) : NULL;
  m->file = f->src ? arena_strdup(&m->arena, f->src->name) : "";
  const char *slash = f->src ? strrchr(f->src->name, '/') : NULL;
  E.dir = slash ? xstrndup(f->src->name, (size_t)(slash - f->src->name)) : xstrdup(".");
  int start_errors = d->nerrors;
  mp_source *stdsrc = diag_add_source(d, "<standard library>", mpsim_stdlib_text, strlen(mpsim_stdlib_text));
  E.stdlib = parse_source(stdsrc, 1, E.a, d);
  /* -D values */
  E.define_exprs = xcalloc((size_t)(o->ndefines + 1), sizeof(ast_expr *));
  E.define_used = xcalloc((size_t)(o->ndefines + 1), sizeof(int));
  for (int i = 0; i < o->ndefines; i++) {
    char name[300];
    snprintf(name, sizeof name, "-D %s", o->define_names[i]);
    mp_source *src = diag_add_source(d, name, o->define_values[i], strlen(o->define_values[i]));
    E.define_exprs[i] = parse_expr_source(src, E.a, d);
  }
  /* the reference node */
  mp_loc none = {f->src, 0, 0};
  new_node(&E, "0", none);
  scope *top = xcalloc(1, sizeof *top);
  top->prefix = "";
  top->file = f;
  E.top = top;
  declare_scope(&E, top, (const ast_stmt *const *)f->system.v, f->system.n);
  resolve_scope(&E, top);
  if (!diag_full(d))
    for (int i = 0; i < f->sections.n; i++) elab_section(&E, f->sections.v[i]);
  check_unused_defines(&E);
  scope_free(top);
  for (int i = 0; i < E.infos.n; i++) free(E.infos.v[i].kinds);
  vec_free(E.infos);
  for (int i = 0; i < E.libs.n; i++) free(E.libs.v[i].path);
  vec_free(E.libs);
  vec_free(E.stack);
  vec_free(E.cstack);
  vec_free(E.defstack);
  vec_free(E.defstack_scope);
  free(E.define_exprs);
  free(E.define_used);
  free(E.dir);
  if (d->nerrors > start_errors) {
    model_free(m);
    return NULL;
  }
  return m;
}

void model_free(mp_model *m) {
  if (!m) return;
  vec_free(m->vars);
  vec_free(m->nodes);
  vec_free(m->elems);
  vec_free(m->signals);
  vec_free(m->sysvars);
  vec_free(m->defs);
  vec_free(m->params);
  vec_free(m->eqs);
  for (int i = 0; i < m->sections.n; i++) {
    m_section *s = &m->sections.v[i];
    vec_free(s->ic);
    vec_free(s->print);
    vec_free(s->sweep_values);
    vec_free(s->fourier);
    vec_free(s->outputs);
  }
  vec_free(m->sections);
  xpool_free(m->pool);
  arena_free(&m->arena);
  free(m);
}

/* prefix then name: what sb_printf("%s%s") would write, without formatting */
static void put2(strbuf *sb, const char *prefix, const char *name) {
  sb_puts(sb, prefix);
  sb_puts(sb, name);
}

void model_var_name(const mp_model *m, int var, strbuf *sb) {
  if (var < 0 || var >= m->vars.n) {
    sb_printf(sb, "x%d", var);
    return;
  }
  const m_var *v = &m->vars.v[var];
  switch (v->kind) {
    case MV_NODE_V: sb_puts(sb, m->nodes.v[v->index].name); break;
    case MV_NODE_VD: put2(sb, "VD.", m->nodes.v[v->index].name); break;
    case MV_ELEM_I: put2(sb, "I.", m->elems.v[v->index].name); break;
    case MV_ELEM_ID: put2(sb, "ID.", m->elems.v[v->index].name); break;
    case MV_ELEM_I2: put2(sb, "I2.", m->elems.v[v->index].name); break;
    case MV_ELEM_ID2: put2(sb, "ID2.", m->elems.v[v->index].name); break;
    case MV_SIGNAL: sb_puts(sb, m->signals.v[v->index].name); break;
    case MV_SIGNAL_D: put2(sb, "VD.", m->signals.v[v->index].name); break;
    case MV_SYSVAR: sb_puts(sb, m->sysvars.v[v->index].name); break;
    case MV_SYSVAR_D: put2(sb, "VD.", m->sysvars.v[v->index].name); break;
    case MV_DEF: sb_puts(sb, m->defs.v[v->index].name); break;
  }
}

void model_xname(void *model, int var, strbuf *sb) { model_var_name(model, var, sb); }
