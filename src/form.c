/* form.c — the extended nodal formulation: unknowns, residuals, structural checks, the sparse
 * Jacobian pattern and the compiled residual/Jacobian programs (see form.h). */
#include "form.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---- which variables are read ------------------------------------------------------------------ */

typedef struct builder {
  mp_system *s;
  const mp_model *m;
  mp_diags *d;
  xpool *p;
  unsigned char *read;      /* variable read by some expression */
  unsigned char *def_needed;/* definition read by an equation (transitively) */
  VEC(xnode *) res;
  VEC(feq) eqs;
  VEC(mp_loc) locs;
  VEC(int) unk_var;
  VEC(int) unk_dvar;
  VEC(char *) unk_name;
  int nvars;
  int *bt_state0;           /* first internal state variable of each BT element */
  int *mutual, nmutual;     /* the M elements (with a value), for the L equations */
  xnode *src;
} builder;

static void mark_read(void *user, int var) { ((unsigned char *)user)[var] = 1; }

static void scan(builder *B, xnode *x) {
  if (x) x_foreach_var(B->p, x, mark_read, B->read);
}

typedef struct defmark {
  builder *B;
  ivec work;
} defmark;

static void mark_def(void *user, int var) {
  defmark *dm = user;
  const m_var *v = &dm->B->m->vars.v[var];
  if (v->kind == MV_DEF && !dm->B->def_needed[v->index]) {
    dm->B->def_needed[v->index] = 1;
    vec_push(dm->work, v->index);
  }
}

/* Definitions read by the equations, directly or through other definitions. */
static void find_needed_defs(builder *B) {
  const mp_model *m = B->m;
  defmark dm = {B, {0}};
  for (int i = 0; i < m->elems.n; i++)
    if (m->elems.v[i].value) x_foreach_var(B->p, m->elems.v[i].value, mark_def, &dm);
  for (int i = 0; i < m->eqs.n; i++) x_foreach_var(B->p, m->eqs.v[i].x, mark_def, &dm);
  while (dm.work.n) {
    int d = dm.work.v[--dm.work.n];
    x_foreach_var(B->p, m->defs.v[d].x, mark_def, &dm);
  }
  vec_free(dm.work);
}

/* ---- unknowns and equations -------------------------------------------------------------------- */

static int add_unknown(builder *B, int var, int dvar, char *name) {
  vec_push(B->unk_var, var);
  vec_push(B->unk_dvar, dvar);
  vec_push(B->unk_name, name);
  return B->unk_var.n - 1;
}

static char *var_name(builder *B, int var) {
  strbuf sb = {0};
  model_var_name(B->m, var, &sb);
  return sb_take(&sb);
}

static void add_eq(builder *B, xnode *r, feq_kind k, int index, int sub, mp_loc loc) {
  feq e = {(uint8_t)k, index, sub};
  vec_push(B->res, r);
  vec_push(B->eqs, e);
  vec_push(B->locs, loc);
}

static xnode *nv(builder *B, int node) { return node ? x_var(B->p, B->m->nodes.v[node].v) : x_num(B->p, 0); }
static xnode *nvd(builder *B, int node) { return node ? x_var(B->p, B->m->nodes.v[node].vd) : x_num(B->p, 0); }
static xnode *across(builder *B, const m_elem *e, int pair) {
  return x_sub(B->p, nv(B, e->n[2 * pair]), nv(B, e->n[2 * pair + 1]));
}
static xnode *across_d(builder *B, const m_elem *e, int pair) {
  return x_sub(B->p, nvd(B, e->n[2 * pair]), nvd(B, e->n[2 * pair + 1]));
}

static int is_four(int t) { return t == EL_T || t == EL_Y || t == EL_N; }

/* Must the through variable of pair `pair` be an unknown? */
static int through_unknown(builder *B, const m_elem *e, int pair) {
  int iv = pair ? e->i2 : e->i, idv = pair ? e->id2 : e->id;
  if (iv < 0) return 0;
  if (B->read[iv] || B->read[idv]) return 1;
  switch (e->type) {
    case EL_E: case EL_L: case EL_R: case EL_S: return 1;
    case EL_T: return pair == 0;
    case EL_N: return pair == 1;
    default: return 0;
  }
}

/* The through variable of pair `pair` as an expression: the unknown, or the constitutive law. */
static xnode *through(builder *B, const m_elem *e, int pair) {
  xpool *p = B->p;
  if (through_unknown(B, e, pair)) return x_var(p, pair ? e->i2 : e->i);
  switch (e->type) {
    case EL_C: return x_mul(p, e->value, across_d(B, e, 0));
    case EL_G: return x_mul(p, e->value, across(B, e, 0));
    case EL_J: return x_mul(p, B->src, e->value);
    case EL_Y: return pair == 0 ? x_mul(p, e->value, across(B, e, 1)) : x_neg(p, x_mul(p, e->value, across(B, e, 0)));
    case EL_T: return x_neg(p, x_mul(p, e->value, x_var(p, e->i))); /* pair 2: I2 = -n I1 */
    case EL_N: return x_num(p, 0);                                   /* the nullator carries nothing */
    default: return x_num(p, 0);
  }
}

/* The constitutive equation that defines an unknown through variable. */
static xnode *constitutive(builder *B, const m_elem *e, int pair) {
  xpool *p = B->p;
  const mp_model *m = B->m;
  xnode *I = x_var(p, pair ? e->i2 : e->i);
  switch (e->type) {
    case EL_E: return x_sub(p, across(B, e, 0), x_mul(p, B->src, e->value));
    case EL_L: {
      xnode *r = x_sub(p, across(B, e, 0), x_mul(p, e->value, x_var(p, e->id)));
      int self = (int)(e - m->elems.v);
      for (int j = 0; j < B->nmutual; j++) {
        const m_elem *mm = &m->elems.v[B->mutual[j]];
        int other = mm->l1 == self ? mm->l2 : mm->l2 == self ? mm->l1 : -1;
        if (other >= 0) r = x_sub(p, r, x_mul(p, mm->value, x_var(p, m->elems.v[other].id)));
      }
      return r;
    }
    case EL_R: return x_sub(p, across(B, e, 0), x_mul(p, e->value, I));
    case EL_S: {
      xnode *c = x_bin(p, X_NE, e->value, x_num(p, 0));
      return x_add(p, x_mul(p, c, across(B, e, 0)), x_mul(p, x_sub(p, x_num(p, 1), c), I));
    }
    case EL_T:
      if (pair == 0) return x_sub(p, across(B, e, 0), x_mul(p, e->value, across(B, e, 1)));
      return x_add(p, I, x_mul(p, e->value, x_var(p, e->i)));
    case EL_N: return pair == 1 ? across(B, e, 0) : I;
    case EL_Y:
      return pair == 0 ? x_sub(p, I, x_mul(p, e->value, across(B, e, 1))) : x_add(p, I, x_mul(p, e->value, across(B, e, 0)));
    case EL_C: return x_sub(p, I, x_mul(p, e->value, across_d(B, e, 0)));
    case EL_G: return x_sub(p, I, x_mul(p, e->value, across(B, e, 0)));
    case EL_J: return x_sub(p, I, x_mul(p, B->src, e->value));
    default: return I;
  }
}

/* A balanced sum keeps expression depth logarithmic for nodes with many elements. */
static xnode *sum_terms(xpool *p, xnode **t, int n) {
  if (n == 0) return x_num(p, 0);
  if (n == 1) return t[0];
  int h = n / 2;
  return x_add(p, sum_terms(p, t, h), sum_terms(p, t + h, n - h));
}

static int env_dvar(void *user, int var) { return ((const mp_model *)user)->vars.v[var].deriv; }
static xnode *env_defbody(void *user, int var) {
  const mp_model *m = user;
  return m->vars.v[var].kind == MV_DEF ? m->defs.v[m->vars.v[var].index].x : NULL;
}

/* BT: Y/U = (b0 + ... + bm s^m)/(a0 + ... + an s^n) realised in controllable canonical form with
 * internal states z1..zn: z_i' = z_{i+1}, an z_n' = u - sum a_k z_{k+1}, y = sum c_k z_{k+1} + d u. */
static void bt_equations(builder *B, const m_elem *e, int ei) {
  xpool *p = B->p;
  int n = e->nden - 1;
  const double *a = e->den, *b = e->num;
  double bn = e->nnum - 1 >= n ? b[n] : 0;
  double dgain = bn / a[n];
  xnode *y = x_var(p, B->m->signals.v[e->out].var);
  if (n == 0) {
    add_eq(B, x_sub(p, y, x_mul(p, x_num(p, b[0] / a[0]), e->value)), FEQ_BLOCK, ei, 0, e->loc);
    return;
  }
  int z0 = B->bt_state0[ei];
  xnode *out = x_mul(p, x_num(p, dgain), e->value);
  xnode *last = x_mul(p, x_num(p, a[n]), x_var(p, z0 + 2 * (n - 1) + 1));
  for (int k = 0; k < n; k++) {
    double bk = k < e->nnum ? b[k] : 0;
    xnode *zk = x_var(p, z0 + 2 * k);
    out = x_add(p, out, x_mul(p, x_num(p, bk - bn * a[k] / a[n]), zk));
    last = x_add(p, last, x_mul(p, x_num(p, a[k]), zk));
  }
  add_eq(B, x_sub(p, y, out), FEQ_BLOCK, ei, 0, e->loc);
  for (int k = 0; k + 1 < n; k++)
    add_eq(B, x_sub(p, x_var(p, z0 + 2 * k + 1), x_var(p, z0 + 2 * (k + 1))), FEQ_BT_STATE, ei, k, e->loc);
  add_eq(B, x_sub(p, last, e->value), FEQ_BT_STATE, ei, n - 1, e->loc);
}

/* ---- structural checks ---------------------------------------------------------------------------- */

static int uf_find(int *par, int x) {
  while (par[x] != x) {
    par[x] = par[par[x]];
    x = par[x];
  }
  return x;
}

static void uf_union(int *par, int a, int b) { par[uf_find(par, a)] = uf_find(par, b); }

static int elem_line_cmp(const mp_model *m, int a, int b) {
  return m->elems.v[a].loc.line < m->elems.v[b].loc.line ? a : b;
}

/* Floating nodes, loops of across sources and cut-sets of through sources (for the transient). */
static int check_topology(builder *B) {
  const mp_model *m = B->m;
  int nn = m->nodes.n, ok = 1;
  int *all = xmalloc(sizeof(int) * (size_t)nn), *noj = xmalloc(sizeof(int) * (size_t)nn);
  for (int i = 0; i < nn; i++) all[i] = noj[i] = i;
  for (int k = 0; k < m->elems.n; k++) {
    const m_elem *e = &m->elems.v[k];
    if (e->type >= EL_M) continue;
    for (int pr = 0; pr < (is_four(e->type) ? 2 : 1); pr++) {
      uf_union(all, e->n[2 * pr], e->n[2 * pr + 1]);
      if (e->type != EL_J) uf_union(noj, e->n[2 * pr], e->n[2 * pr + 1]);
    }
  }
  for (int i = 1; i < nn && ok; i++) {
    if (uf_find(all, i) != uf_find(all, 0)) {
      diag_error(B->d, m->nodes.v[i].loc, "the node '%s' has no path to the reference node 0 through the elements "
                 "(a floating node: its across variable is undetermined)", m->nodes.v[i].name);
      ok = 0;
    } else if (uf_find(noj, i) != uf_find(noj, 0)) {
      /* the cut-set: the J elements joining this group to the rest */
      int first = -1;
      for (int k = 0; k < m->elems.n; k++) {
        const m_elem *e = &m->elems.v[k];
        if (e->type != EL_J) continue;
        int a = uf_find(noj, e->n[0]) == uf_find(noj, i), b = uf_find(noj, e->n[1]) == uf_find(noj, i);
        if (a != b) first = first < 0 ? k : elem_line_cmp(m, first, k);
      }
      mp_loc l = first >= 0 ? m->elems.v[first].loc : m->nodes.v[i].loc;
      diag_error(B->d, l, "a cut-set made only of through sources: the node '%s' is joined to the rest of the "
                 "system only by J elements%s%s, so its across variable is undetermined",
                 m->nodes.v[i].name, first >= 0 ? " such as " : "", first >= 0 ? m->elems.v[first].name : "");
      ok = 0;
    }
  }
  /* loops of E elements */
  for (int i = 0; i < nn; i++) all[i] = i;
  for (int k = 0; k < m->elems.n && ok; k++) {
    const m_elem *e = &m->elems.v[k];
    if (e->type != EL_E) continue;
    if (uf_find(all, e->n[0]) == uf_find(all, e->n[1])) {
      /* name the loop: E elements on the path between the two nodes */
      strbuf sb = {0};
      int first = k;
      int *prev = xmalloc(sizeof(int) * (size_t)nn), *via = xmalloc(sizeof(int) * (size_t)nn);
      int *queue = xmalloc(sizeof(int) * (size_t)nn);
      for (int i = 0; i < nn; i++) prev[i] = -2;
      int qh = 0, qt = 0;
      queue[qt++] = e->n[0];
      prev[e->n[0]] = -1;
      while (qh < qt && prev[e->n[1]] == -2) {
        int u = queue[qh++];
        for (int j = 0; j < k; j++) {
          const m_elem *f = &m->elems.v[j];
          if (f->type != EL_E) continue;
          int w = f->n[0] == u ? f->n[1] : f->n[1] == u ? f->n[0] : -1;
          if (w < 0 || prev[w] != -2) continue;
          prev[w] = u;
          via[w] = j;
          queue[qt++] = w;
        }
      }
      sb_puts(&sb, e->name);
      for (int w = e->n[1]; w >= 0 && prev[w] >= 0; w = prev[w]) {
        sb_printf(&sb, ", %s", m->elems.v[via[w]].name);
        first = elem_line_cmp(m, first, via[w]);
      }
      diag_error(B->d, m->elems.v[first].loc, "a loop made only of across sources (%s): their across variables "
                 "are over-determined", sb_str(&sb));
      sb_free(&sb);
      free(prev);
      free(via);
      free(queue);
      ok = 0;
      break;
    }
    uf_union(all, e->n[0], e->n[1]);
  }
  free(all);
  free(noj);
  return ok;
}

typedef struct sigdeps {
  builder *B;
  ivec *out;
  unsigned char *seen_def;
} sigdeps;

static void collect_sig(void *user, int var) {
  sigdeps *sd = user;
  const m_var *v = &sd->B->m->vars.v[var];
  if (v->kind == MV_SIGNAL) vec_push(*sd->out, v->index);
  if (v->kind == MV_DEF && !sd->seen_def[v->index]) {
    sd->seen_def[v->index] = 1;
    x_foreach_var(sd->B->p, sd->B->m->defs.v[v->index].x, collect_sig, sd);
  }
}

/* A loop of blocks with no integrator in it is an algebraic loop of signals. */
static int check_block_loops(builder *B) {
  const mp_model *m = B->m;
  int ns = m->signals.n, ok = 1;
  if (!ns) return 1;
  ivec *deps = xcalloc((size_t)ns, sizeof *deps);
  unsigned char *seen = xcalloc((size_t)(m->defs.n + 1), 1);
  for (int s = 0; s < ns; s++) {
    int ei = m->signals.v[s].elem;
    if (ei < 0) continue;
    const m_elem *e = &m->elems.v[ei];
    if (e->type == EL_BI || !e->value) continue;
    if (e->type == EL_BT && e->nnum < e->nden) continue; /* strictly proper: no direct path */
    memset(seen, 0, (size_t)(m->defs.n + 1));
    sigdeps sd = {B, &deps[s], seen};
    x_foreach_var(B->p, e->value, collect_sig, &sd);
  }
  /* iterative DFS with colours */
  unsigned char *colour = xcalloc((size_t)ns, 1);
  int *stack = xmalloc(sizeof(int) * (size_t)ns), *edge = xmalloc(sizeof(int) * (size_t)ns);
  for (int s0 = 0; s0 < ns && ok; s0++) {
    if (colour[s0]) continue;
    int sp = 0;
    stack[sp] = s0;
    edge[sp] = 0;
    colour[s0] = 1;
    while (sp >= 0 && ok) {
      int u = stack[sp];
      if (edge[sp] < deps[u].n) {
        int w = deps[u].v[edge[sp]++];
        if (colour[w] == 1) {
          strbuf sb = {0};
          int k = sp;
          while (k > 0 && stack[k] != w) k--;
          int first = m->signals.v[stack[k]].elem;
          for (int j = k; j <= sp; j++) {
            sb_printf(&sb, "%s -> ", m->signals.v[stack[j]].name);
            first = elem_line_cmp(m, first, m->signals.v[stack[j]].elem);
          }
          sb_puts(&sb, m->signals.v[w].name);
          diag_error(B->d, m->elems.v[first].loc, "a loop of blocks without an integrator: %s (an algebraic loop; "
                     "put a BI in it or write it as an implicit equation)", sb_str(&sb));
          sb_free(&sb);
          ok = 0;
        } else if (!colour[w]) {
          colour[w] = 1;
          stack[++sp] = w;
          edge[sp] = 0;
        }
      } else {
        colour[u] = 2;
        sp--;
      }
    }
  }
  for (int s = 0; s < ns; s++) vec_free(deps[s]);
  free(deps);
  free(seen);
  free(colour);
  free(stack);
  free(edge);
  return ok;
}

int form_matching(int nr, int nc, const int *rowptr, const int *cols, int *col_of, int *row_of, int preset) {
  if (!preset) {
    for (int i = 0; i < nr; i++) col_of[i] = -1;
    for (int j = 0; j < nc; j++) row_of[j] = -1;
  }
  int matched = 0;
  /* a cheap first pass, then augmenting paths (depth first, with an explicit stack) */
  for (int r = 0; r < nr; r++) {
    if (col_of[r] != -1) continue;
    for (int k = rowptr[r]; k < rowptr[r + 1]; k++)
      if (row_of[cols[k]] == -1) {
        row_of[cols[k]] = r;
        col_of[r] = cols[k];
        matched++;
        break;
      }
  }
  int *stack = xmalloc(sizeof(int) * (size_t)(nr + 1)), *pos = xmalloc(sizeof(int) * (size_t)(nr + 1));
  int *via = xmalloc(sizeof(int) * (size_t)(nr + 1)), *seen = xcalloc((size_t)nc + 1, sizeof(int));
  int stamp = 0;
  for (int r0 = 0; r0 < nr; r0++) {
    if (col_of[r0] != -1) continue;
    stamp++;
    int sp = 0, found = -1;
    stack[0] = r0;
    pos[0] = rowptr[r0];
    while (sp >= 0) {
      int r = stack[sp];
      if (pos[sp] >= rowptr[r + 1]) {
        sp--;
        continue;
      }
      int c = cols[pos[sp]++];
      if (seen[c] == stamp || row_of[c] == -2) continue;
      seen[c] = stamp;
      via[sp] = c;
      if (row_of[c] == -1) {
        found = sp;
        break;
      }
      stack[++sp] = row_of[c];
      pos[sp] = rowptr[row_of[c]];
    }
    if (found < 0) continue;
    for (int k = found; k >= 0; k--) {
      row_of[via[k]] = stack[k];
      col_of[stack[k]] = via[k];
    }
    matched++;
  }
  free(stack);
  free(pos);
  free(via);
  free(seen);
  return matched;
}

/* ---- pattern and programs -------------------------------------------------------------------------- */

typedef struct entry {
  int row, col;
  int deriv;
  xnode *x;
} entry;

typedef VEC(entry) entvec;

typedef struct colvars {
  mp_system *s;
  int row;
  entvec *ents;
} colvars;

static void add_partial(void *user, int var) {
  colvars *cv = user;
  mp_system *s = cv->s;
  int col = var < s->nvars ? s->var_unk[var] : -1, deriv = 0;
  if (col < 0 && var < s->nvars) {
    col = s->dvar_unk[var];
    deriv = 1;
  }
  if (col < 0) return;
  xnode *px = x_diff(s->pool, s->res[cv->row], var);
  if (x_is_num(px, 0)) return;
  entry e = {cv->row, col, deriv, px};
  vec_push(*cv->ents, e);
}

/* Stable counting sort of src[0..m) into dst by one key in [0, nkeys): 0 deriv, 1 row, 2 col. */
static void entry_count_sort(const entry *src, entry *dst, int m, int nkeys, int which, int *cnt) {
  memset(cnt, 0, sizeof(int) * (size_t)(nkeys + 1));
#define ENTRY_KEY(e) (which == 0 ? (e).deriv : which == 1 ? (e).row : (e).col)
  for (int k = 0; k < m; k++) cnt[ENTRY_KEY(src[k]) + 1]++;
  for (int i = 0; i < nkeys; i++) cnt[i + 1] += cnt[i];
  for (int k = 0; k < m; k++) dst[cnt[ENTRY_KEY(src[k])]++] = src[k];
#undef ENTRY_KEY
}

/* Orders the entries by column, then row, then deriv, in linear time: three stable passes from
 * the least significant key. (No two entries share all three keys, so this is the one order.) */
static void sort_entries(entvec *ents, int n) {
  int m = ents->n;
  if (m < 2) return;
  entry *tmp = xmalloc(sizeof(entry) * (size_t)m);
  int *cnt = xmalloc(sizeof(int) * (size_t)((n > 3 ? n : 3) + 1));
  entry_count_sort(ents->v, tmp, m, 3, 0, cnt);
  entry_count_sort(tmp, ents->v, m, n, 1, cnt);
  entry_count_sort(ents->v, tmp, m, n, 2, cnt);
  memcpy(ents->v, tmp, sizeof(entry) * (size_t)m);
  free(cnt);
  free(tmp);
}

/* The Jacobian pattern of s->res (colptr, rowind, diag_pos, nnz, npart, part_pos, part_deriv) and
 * the partials in pattern order (parts_out). Rows 0..nnodes-1 (the node rows) also get a diagonal
 * entry, for gmin stepping. */
static void build_pattern(mp_system *s, int nnodes, entvec *parts_out) {
  int n = s->n;
  entvec ents = {0};
  for (int i = 0; i < n; i++) {
    colvars cv = {s, i, &ents};
    x_foreach_var(s->pool, s->res[i], add_partial, &cv);
  }
  for (int i = 0; i < nnodes; i++) {
    entry e = {i, i, 2, NULL};
    vec_push(ents, e);
  }
  sort_entries(&ents, n);
  s->colptr = xcalloc((size_t)n + 1, sizeof(int));
  s->rowind = xmalloc(sizeof(int) * (size_t)(ents.n ? ents.n : 1));
  s->diag_pos = xmalloc(sizeof(int) * (size_t)(n ? n : 1));
  for (int i = 0; i < n; i++) s->diag_pos[i] = -1;
  int nnz = 0;
  entvec parts = {0};
  ivec pos = {0};
  for (int k = 0; k < ents.n; k++) {
    const entry *e = &ents.v[k];
    if (!(nnz > 0 && k > 0 && ents.v[k - 1].row == e->row && ents.v[k - 1].col == e->col)) {
      s->rowind[nnz++] = e->row;
      s->colptr[e->col + 1]++;
    }
    if (e->row == e->col && e->row < nnodes) s->diag_pos[e->row] = nnz - 1;
    if (e->x) {
      vec_push(parts, *e);
      vec_push(pos, nnz - 1);
    }
  }
  for (int c = 0; c < n; c++) s->colptr[c + 1] += s->colptr[c];
  s->nnz = nnz;
  s->npart = parts.n;
  s->part_pos = pos.v ? pos.v : xmalloc(sizeof(int));
  s->part_deriv = xmalloc((size_t)(parts.n ? parts.n : 1));
  for (int k = 0; k < parts.n; k++) s->part_deriv[k] = (unsigned char)parts.v[k].deriv;
  vec_free(ents);
  *parts_out = parts;
}

static void mark_differential(mp_system *s, const entvec *parts) {
  s->differential = xcalloc((size_t)(s->n ? s->n : 1), 1);
  for (int k = 0; k < parts->n; k++)
    if (parts->v[k].deriv == 1) s->differential[parts->v[k].col] = 1;
}

/* The programs: the residuals alone (prog_res), and the residuals with every partial (prog). */
static void compile_programs(mp_system *s, const entvec *parts) {
  int n = s->n;
  xnode **outs = xmalloc(sizeof(xnode *) * (size_t)(n + parts->n + 1));
  for (int i = 0; i < n; i++) outs[i] = s->res[i];
  s->linear = 1;
  for (int k = 0; k < parts->n; k++) {
    outs[n + k] = parts->v[k].x;
    if (parts->v[k].x->kind != X_NUM) s->linear = 0;
  }
  s->prog = xprog_compile_split(s->pool, n + parts->n, outs, n, &s->prog_res);
  free(outs);
}

void form_compile_jacobian(mp_system *s) {
  entvec parts = {0};
  build_pattern(s, 0, &parts);
  mark_differential(s, &parts);
  compile_programs(s, &parts);
  vec_free(parts);
}

typedef struct defcollect {
  const mp_model *m;
  ivec list;
} defcollect;

static void collect_def(void *user, int var) {
  defcollect *dc = user;
  if (dc->m->vars.v[var].kind == MV_DEF) vec_push(dc->list, dc->m->vars.v[var].index);
}

/* Appends definition d after the output definitions it reads (post-order). Definitions that
 * are unknowns come from the solution and need no program. */
static void order_outdef(builder *B, int d, unsigned char *state, int depth) {
  const mp_model *m = B->m;
  mp_system *s = B->s;
  if (state[d] || B->def_needed[d] || depth > 10000) return;
  state[d] = 1;
  defcollect dc = {m, {0}};
  x_foreach_var(B->p, m->defs.v[d].x, collect_def, &dc);
  for (int i = 0; i < dc.list.n; i++) order_outdef(B, dc.list.v[i], state, depth + 1);
  vec_free(dc.list);
  xnode *body = m->defs.v[d].x;
  s->outdef_var[s->nouts_def] = m->defs.v[d].var;
  s->outdef_prog[s->nouts_def++] = xprog_compile(B->p, 1, &body);
}

/* Where an unknown's variable was declared, for messages. */
static mp_loc unknown_loc(const mp_model *m, int var) {
  mp_loc none = {NULL, 0, 0};
  if (var < 0 || var >= m->vars.n) return none;
  const m_var *v = &m->vars.v[var];
  switch (v->kind) {
    case MV_NODE_V: return m->nodes.v[v->index].loc;
    case MV_ELEM_I: case MV_ELEM_I2: return m->elems.v[v->index].loc;
    case MV_SIGNAL: return m->signals.v[v->index].loc;
    case MV_SYSVAR: return m->sysvars.v[v->index].loc;
    case MV_DEF: return m->defs.v[v->index].loc;
    default: return none;
  }
}

/* ---- entry ------------------------------------------------------------------------------------------- */

mp_system *form_build(const mp_model *m, mp_diags *d) {
  mp_system *s = xcalloc(1, sizeof *s);
  builder B;
  memset(&B, 0, sizeof B);
  B.s = s;
  B.m = m;
  B.d = d;
  B.p = m->pool;
  s->m = m;
  s->pool = m->pool;
  /* internal variables: BT states (value, derivative) and the source scale */
  B.nvars = m->vars.n;
  B.bt_state0 = xcalloc((size_t)(m->elems.n + 1), sizeof(int));
  for (int i = 0; i < m->elems.n; i++)
    if (m->elems.v[i].type == EL_BT && m->elems.v[i].nden > 1) {
      B.bt_state0[i] = B.nvars;
      B.nvars += 2 * (m->elems.v[i].nden - 1);
    }
  s->src_var = B.nvars++;
  s->nvars = B.nvars;
  B.src = x_var(B.p, s->src_var);
  B.mutual = xcalloc((size_t)(m->elems.n + 1), sizeof(int));
  for (int i = 0; i < m->elems.n; i++)
    if (m->elems.v[i].type == EL_M && m->elems.v[i].value) B.mutual[B.nmutual++] = i;
  B.read = xcalloc((size_t)B.nvars, 1);
  B.def_needed = xcalloc((size_t)(m->defs.n + 1), 1);
  for (int i = 0; i < m->elems.n; i++) scan(&B, m->elems.v[i].value);
  for (int i = 0; i < m->eqs.n; i++) scan(&B, m->eqs.v[i].x);
  for (int i = 0; i < m->defs.n; i++) scan(&B, m->defs.v[i].x);
  for (int k = 0; k < m->sections.n; k++) {
    const m_section *sec = &m->sections.v[k];
    for (int i = 0; i < sec->print.n; i++) scan(&B, sec->print.v[i].x);
    for (int i = 0; i < sec->fourier.n; i++) scan(&B, sec->fourier.v[i].x);
    for (int i = 0; i < sec->outputs.n; i++) scan(&B, sec->outputs.v[i].x);
  }
  find_needed_defs(&B);
  int ok = check_topology(&B) && check_block_loops(&B);
  if (!ok) goto fail;

  /* unknowns, in the order of their equations */
  for (int i = 1; i < m->nodes.n; i++) add_unknown(&B, m->nodes.v[i].v, m->nodes.v[i].vd, xstrdup(m->nodes.v[i].name));
  for (int k = 0; k < m->elems.n; k++) {
    const m_elem *e = &m->elems.v[k];
    for (int pr = 0; pr < 2; pr++) {
      if (pr == 1 && !is_four(e->type)) break;
      if (through_unknown(&B, e, pr)) {
        int iv = pr ? e->i2 : e->i, idv = pr ? e->id2 : e->id;
        add_unknown(&B, iv, idv, var_name(&B, iv));
      }
    }
  }
  for (int k = 0; k < m->signals.n; k++)
    add_unknown(&B, m->signals.v[k].var, m->signals.v[k].dvar, xstrdup(m->signals.v[k].name));
  for (int k = 0; k < m->elems.n; k++) {
    const m_elem *e = &m->elems.v[k];
    if (e->type != EL_BT || e->nden <= 1) continue;
    for (int z = 0; z < e->nden - 1; z++) {
      strbuf sb = {0};
      sb_printf(&sb, "%s.z%d", e->name, z + 1);
      add_unknown(&B, B.bt_state0[k] + 2 * z, B.bt_state0[k] + 2 * z + 1, sb_take(&sb));
    }
  }
  for (int k = 0; k < m->sysvars.n; k++)
    add_unknown(&B, m->sysvars.v[k].var, m->sysvars.v[k].dvar, xstrdup(m->sysvars.v[k].name));
  for (int k = 0; k < m->defs.n; k++)
    if (B.def_needed[k]) add_unknown(&B, m->defs.v[k].var, -1, xstrdup(m->defs.v[k].name));
  s->n = B.unk_var.n;
  s->unk_var = B.unk_var.v;
  s->unk_dvar = B.unk_dvar.v;
  s->unk_name = B.unk_name.v;
  B.unk_var.v = B.unk_dvar.v = NULL;
  B.unk_name.v = NULL;
  s->var_unk = xmalloc(sizeof(int) * (size_t)B.nvars);
  s->dvar_unk = xmalloc(sizeof(int) * (size_t)B.nvars);
  for (int v = 0; v < B.nvars; v++) s->var_unk[v] = s->dvar_unk[v] = -1;
  for (int k = 0; k < s->n; k++) {
    s->var_unk[s->unk_var[k]] = k;
    if (s->unk_dvar[k] >= 0) s->dvar_unk[s->unk_dvar[k]] = k;
  }

  /* equations: continuity, elements, blocks, BT states, SYSVARs, definitions */
  {
    int nn = m->nodes.n;
    VEC(xnode *) *terms = xcalloc((size_t)nn, sizeof *terms);
    for (int k = 0; k < m->elems.n; k++) {
      const m_elem *e = &m->elems.v[k];
      if (e->type >= EL_M) continue;
      for (int pr = 0; pr < (is_four(e->type) ? 2 : 1); pr++) {
        xnode *t = through(&B, e, pr);
        if (x_is_num(t, 0)) continue;
        vec_push(terms[e->n[2 * pr]], t);
        vec_push(terms[e->n[2 * pr + 1]], x_neg(B.p, t));
      }
    }
    for (int i = 1; i < nn; i++) add_eq(&B, sum_terms(B.p, terms[i].v, terms[i].n), FEQ_NODE, i, 0, m->nodes.v[i].loc);
    for (int i = 0; i < nn; i++) vec_free(terms[i]);
    free(terms);
  }
  for (int k = 0; k < m->elems.n; k++) {
    const m_elem *e = &m->elems.v[k];
    for (int pr = 0; pr < 2; pr++) {
      if (pr == 1 && !is_four(e->type)) break;
      if (through_unknown(&B, e, pr)) add_eq(&B, constitutive(&B, e, pr), pr ? FEQ_ELEM2 : FEQ_ELEM, k, 0, e->loc);
    }
  }
  for (int k = 0; k < m->signals.n; k++) {
    int ei = m->signals.v[k].elem;
    const m_elem *e = &m->elems.v[ei];
    xnode *out = x_var(B.p, m->signals.v[k].var);
    switch (e->type) {
      case EL_BI: add_eq(&B, x_sub(B.p, x_var(B.p, m->signals.v[k].dvar), e->value), FEQ_BLOCK, ei, 0, e->loc); break;
      case EL_BS: add_eq(&B, x_sub(B.p, out, e->value), FEQ_BLOCK, ei, 0, e->loc); break;
      case EL_BD: {
        xenv env = {(void *)m, env_dvar, env_defbody};
        int bad = -1;
        xnode *dv = x_ddt(B.p, e->value, &env, &bad);
        if (!dv) {
          strbuf sb = {0};
          model_var_name(m, bad, &sb);
          diag_error(d, e->loc, "the differentiator '%s' needs the derivative of '%s', which is not available",
                     e->name, sb_str(&sb));
          sb_free(&sb);
          ok = 0;
          dv = x_num(B.p, 0);
        }
        add_eq(&B, x_sub(B.p, out, dv), FEQ_BLOCK, ei, 0, e->loc);
        break;
      }
      case EL_BT: bt_equations(&B, e, ei); break;
      default: break;
    }
  }
  for (int k = 0; k < m->eqs.n; k++) add_eq(&B, m->eqs.v[k].x, FEQ_SYSVAR, k, 0, m->eqs.v[k].loc);
  for (int k = 0; k < m->defs.n; k++)
    if (B.def_needed[k]) add_eq(&B, x_sub(B.p, x_var(B.p, m->defs.v[k].var), m->defs.v[k].x), FEQ_DEF, k, 0, m->defs.v[k].loc);
  if (!ok) goto fail;
  if (B.res.n != s->n) {
    mp_loc l = {NULL, 0, 0};
    diag_error(d, l, "internal: %d equations for %d unknowns", B.res.n, s->n);
    goto fail;
  }
  s->res = B.res.v;
  s->eqs = B.eqs.v;
  s->eq_loc = B.locs.v;
  B.res.v = NULL;
  B.eqs.v = NULL;
  B.locs.v = NULL;

  /* pattern, differential unknowns, structural matching */
  entvec parts = {0};
  build_pattern(s, m->nodes.n - 1, &parts);
  mark_differential(s, &parts);
  {
    int n = s->n;
    int *rowptr = xcalloc((size_t)n + 1, sizeof(int)), *cols = xmalloc(sizeof(int) * (size_t)(parts.n + 1));
    for (int k = 0; k < parts.n; k++) rowptr[parts.v[k].row + 1]++;
    for (int i = 0; i < n; i++) rowptr[i + 1] += rowptr[i];
    int *fill = xmalloc(sizeof(int) * (size_t)(n ? n : 1));
    for (int i = 0; i < n; i++) fill[i] = rowptr[i];
    for (int k = 0; k < parts.n; k++) cols[fill[parts.v[k].row]++] = parts.v[k].col;
    int *col_of = xmalloc(sizeof(int) * (size_t)(n ? n : 1)), *row_of = xmalloc(sizeof(int) * (size_t)(n ? n : 1));
    int matched = form_matching(n, n, rowptr, cols, col_of, row_of, 0);
    if (matched < n) {
      strbuf eqs = {0}, unk = {0};
      int shown = 0, first = -1;
      for (int i = 0; i < n; i++)
        if (col_of[i] < 0) {
          if (shown++ < 5) {
            if (eqs.len) sb_puts(&eqs, ", ");
            form_eq_name(s, i, &eqs);
          }
          if (first < 0 || (s->eq_loc[i].line && s->eq_loc[i].line < s->eq_loc[first].line)) first = i;
        }
      shown = 0;
      for (int c = 0; c < n; c++)
        if (row_of[c] < 0 && shown++ < 5) sb_printf(&unk, "%s%s", unk.len ? ", " : "", s->unk_name[c]);
      int firstc = -1;
      for (int c2 = 0; c2 < n; c2++)
        if (row_of[c2] < 0) {
          firstc = c2;
          break;
        }
      mp_loc at = firstc >= 0 ? unknown_loc(m, s->unk_var[firstc]) : s->eq_loc[first];
      if (!at.line) at = s->eq_loc[first];
      diag_error(d, at, "the equations are structurally singular: %d unknown%s (%s) that no equation "
                 "determines, and equations (%s) that determine nothing new", n - matched, n - matched == 1 ? "" : "s",
                 sb_str(&unk), sb_str(&eqs));
      sb_free(&eqs);
      sb_free(&unk);
      ok = 0;
    }
    free(rowptr);
    free(cols);
    free(fill);
    free(col_of);
    free(row_of);
  }
  if (!ok) {
    vec_free(parts);
    goto fail;
  }
  compile_programs(s, &parts);
  vec_free(parts);
  s->vals = xcalloc((size_t)s->nvars, sizeof(double));
  s->vals[s->src_var] = 1;
  s->out = xcalloc((size_t)(s->n + s->npart + 1), sizeof(double));
  s->jac = xcalloc((size_t)(s->nnz ? s->nnz : 1), sizeof(double));
  /* definitions evaluated for output, in dependency order */
  {
    int nd = m->defs.n;
    s->outdef_var = xmalloc(sizeof(int) * (size_t)(nd ? nd : 1));
    s->outdef_prog = xmalloc(sizeof(xprog *) * (size_t)(nd ? nd : 1));
    unsigned char *state = xcalloc((size_t)(nd ? nd : 1), 1);
    for (int d0 = 0; d0 < nd; d0++) order_outdef(&B, d0, state, 0);
    free(state);
  }
  free(B.read);
  free(B.def_needed);
  free(B.bt_state0);
  free(B.mutual);
  return s;
fail:
  for (int i = 0; i < B.unk_name.n && B.unk_name.v; i++) free(B.unk_name.v[i]);
  vec_free(B.unk_name);
  vec_free(B.unk_var);
  vec_free(B.unk_dvar);
  vec_free(B.res);
  vec_free(B.eqs);
  vec_free(B.locs);
  free(B.read);
  free(B.def_needed);
  free(B.bt_state0);
  free(B.mutual);
  form_free(s);
  return NULL;
}

void form_free(mp_system *s) {
  if (!s) return;
  if (s->unk_name)
    for (int i = 0; i < s->n; i++) free(s->unk_name[i]);
  free(s->unk_name);
  free(s->unk_var);
  free(s->unk_dvar);
  free(s->var_unk);
  free(s->dvar_unk);
  free(s->differential);
  free(s->res);
  free(s->eqs);
  free(s->eq_loc);
  free(s->colptr);
  free(s->rowind);
  xprog_free(s->prog);
  xprog_free(s->prog_res);
  free(s->part_pos);
  free(s->part_deriv);
  free(s->diag_pos);
  free(s->vals);
  free(s->out);
  free(s->jac);
  for (int i = 0; i < s->nouts_def; i++) xprog_free(s->outdef_prog[i]);
  free(s->outdef_var);
  free(s->outdef_prog);
  form_lin_free(s->lin);
  free(s);
}

void form_set(mp_system *s, double t, const double *x, const double *xd) {
  (void)t;
  double *v = s->vals;
  for (int k = 0; k < s->n; k++) {
    v[s->unk_var[k]] = x[k];
    if (s->unk_dvar[k] >= 0) v[s->unk_dvar[k]] = xd ? xd[k] : 0;
  }
}

int form_eval(mp_system *s, double t, const double *x, const double *xd, double cj, double *r, int jac, int *bad_eq) {
  form_set(s, t, x, xd);
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  xprog_eval(jac || !s->prog_res ? s->prog : s->prog_res, &ev, s->out);
  int n = s->n, status = 0;
  for (int i = 0; i < n; i++) {
    r[i] = s->out[i];
    if (!isfinite(r[i]) && !status) {
      status = 1;
      if (bad_eq) *bad_eq = i;
    }
  }
  if (jac) {
    memset(s->jac, 0, sizeof(double) * (size_t)s->nnz);
    const double *pv = s->out + n;
    for (int k = 0; k < s->npart; k++) s->jac[s->part_pos[k]] += s->part_deriv[k] ? cj * pv[k] : pv[k];
  }
  return status;
}

void form_eval_outdefs(mp_system *s, double t) {
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  for (int i = 0; i < s->nouts_def; i++) xprog_eval(s->outdef_prog[i], &ev, &s->vals[s->outdef_var[i]]);
}

void form_eq_name(const mp_system *s, int eq, strbuf *sb) {
  const mp_model *m = s->m;
  const feq *q = &s->eqs[eq];
  switch (q->kind) {
    case FEQ_NODE: sb_printf(sb, "continuity of node %s", m->nodes.v[q->index].name); break;
    case FEQ_ELEM: sb_printf(sb, "%s (%s)", m->elems.v[q->index].name, el_type_names[m->elems.v[q->index].type]); break;
    case FEQ_ELEM2:
      sb_printf(sb, "%s (%s, pair 2)", m->elems.v[q->index].name, el_type_names[m->elems.v[q->index].type]);
      break;
    case FEQ_BLOCK: sb_printf(sb, "%s (%s)", m->elems.v[q->index].name, el_type_names[m->elems.v[q->index].type]); break;
    case FEQ_BT_STATE: sb_printf(sb, "%s (BT state %d)", m->elems.v[q->index].name, q->sub + 1); break;
    case FEQ_SYSVAR: sb_printf(sb, "equation at line %d", m->eqs.v[q->index].loc.line); break;
    case FEQ_DEF: sb_printf(sb, "definition %s", m->defs.v[q->index].name); break;
  }
}

/* Names for printing: unknowns by their names, derivatives as s*name, others as the model does. */
typedef struct printctx {
  const mp_system *s;
} printctx;

static void print_name(void *user, int var, strbuf *sb) {
  const mp_system *s = ((printctx *)user)->s;
  if (var == s->src_var) {
    sb_puts(sb, "1");
    return;
  }
  if (var < s->nvars && s->var_unk[var] >= 0) {
    sb_puts(sb, s->unk_name[s->var_unk[var]]);
    return;
  }
  if (var < s->nvars && s->dvar_unk[var] >= 0) {
    sb_printf(sb, "VD.%s", s->unk_name[s->dvar_unk[var]]);
    return;
  }
  model_var_name(s->m, var, sb);
}

static xnode *zero_unknown(void *user, int var) {
  mp_system *s = user;
  if (var == s->src_var) return x_num(s->pool, 1);
  if (var < s->nvars && (s->var_unk[var] >= 0 || s->dvar_unk[var] >= 0)) return x_num(s->pool, 0);
  return NULL;
}

static xnode *one_source(void *user, int var) {
  mp_system *s = user;
  return var == s->src_var ? x_num(s->pool, 1) : NULL;
}

void form_print(const mp_system *s, FILE *f) {
  const mp_model *m = s->m;
  mp_system *ms = (mp_system *)s;
  printctx pc = {s};
  fprintf(f, "%s: %d unknowns, %d equations, %d nonzeros in the Jacobian%s\n", m->title ? m->title : m->file, s->n, s->n,
          s->nnz, s->linear ? " (linear, constant coefficients)" : "");
  fprintf(f, "unknowns:");
  for (int k = 0; k < s->n; k++) fprintf(f, "%s %s%s", k ? "," : "", s->unk_name[k], s->differential[k] ? "'" : "");
  fprintf(f, "\n(a ' marks an unknown whose derivative appears; entries are dF/dx + s*dF/dx')\n\n");
  /* rows: gather the entries of each row from the CSC pattern and the program's partials */
  strbuf sb = {0};
  for (int i = 0; i < s->n; i++) {
    sb.len = 0;
    if (sb.s) sb.s[0] = 0;
    form_eq_name(s, i, &sb);
    fprintf(f, "%3d  %s\n", i + 1, sb_str(&sb));
    for (int c = 0; c < s->n; c++) {
      int has = 0;
      for (int k = s->colptr[c]; k < s->colptr[c + 1]; k++) has |= s->rowind[k] == i;
      if (!has) continue;
      xnode *px = x_diff(ms->pool, s->res[i], s->unk_var[c]);
      px = x_subst(ms->pool, px, one_source, ms);
      xnode *pd = s->unk_dvar[c] >= 0 ? x_subst(ms->pool, x_diff(ms->pool, s->res[i], s->unk_dvar[c]), one_source, ms)
                                       : x_num(ms->pool, 0);
      if (x_is_num(px, 0) && x_is_num(pd, 0)) continue;
      sb.len = 0;
      if (sb.s) sb.s[0] = 0;
      if (!x_is_num(px, 0)) x_print(ms->pool, px, &sb, print_name, &pc);
      if (!x_is_num(pd, 0)) {
        int neg = pd->kind == X_NUM && pd->num < 0;
        if (!x_is_num(px, 0)) sb_puts(&sb, neg ? " - " : " + ");
        else if (neg) sb_puts(&sb, "-");
        if (pd->kind == X_NUM) {
          double coef = fabs(pd->num);
          if (coef != 1) {
            char buf[40];
            fmt_num(buf, sizeof buf, coef);
            sb_printf(&sb, "%s*", buf);
          }
          sb_puts(&sb, "s");
        } else {
          sb_puts(&sb, "s*");
          int paren = pd->kind == X_ADD || pd->kind == X_SUB;
          if (paren) sb_putc(&sb, '(');
          x_print(ms->pool, pd, &sb, print_name, &pc);
          if (paren) sb_putc(&sb, ')');
        }
      }
      fprintf(f, "       %-16s %s\n", s->unk_name[c], sb_str(&sb));
    }
    xnode *rhs = x_sub(ms->pool, x_num(ms->pool, 0), x_subst(ms->pool, s->res[i], zero_unknown, ms));
    if (x_is_num(rhs, 0)) rhs = x_num(ms->pool, 0); /* no -0 */
    sb.len = 0;
    if (sb.s) sb.s[0] = 0;
    x_print(ms->pool, rhs, &sb, print_name, &pc);
    fprintf(f, "       %-16s %s\n", "= right side", sb_str(&sb));
  }
  sb_free(&sb);
}

void form_prime_defs(mp_system *s, double t, double *x) {
  const mp_model *m = s->m;
  /* definitions may read each other: a few passes settle any order */
  for (int pass = 0; pass < 4; pass++) {
    form_set(s, t, x, NULL);
    s->vals[s->src_var] = 1;
    xeval ev = {s->vals, t, s->delay, s->delay_user};
    for (int k = 0; k < s->n; k++) {
      if (s->eqs[k].kind != FEQ_DEF) continue;
      int v = s->unk_var[k];
      double val = x_eval(s->pool, m->defs.v[m->vars.v[v].index].x, &ev);
      if (isfinite(val)) x[k] = s->vals[v] = val;
    }
  }
}

void form_jac_split(mp_system *s, double t, const double *x, const double *xd, double *G, double *C) {
  form_set(s, t, x, xd);
  s->vals[s->src_var] = 1;
  xeval ev = {s->vals, t, s->delay, s->delay_user};
  xprog_eval(s->prog, &ev, s->out);
  memset(G, 0, sizeof(double) * (size_t)s->nnz);
  memset(C, 0, sizeof(double) * (size_t)s->nnz);
  const double *pv = s->out + s->n;
  for (int k = 0; k < s->npart; k++) {
    if (s->part_deriv[k]) C[s->part_pos[k]] += pv[k];
    else G[s->part_pos[k]] += pv[k];
  }
}

int form_input_vector(const mp_system *s, int elem, double *B) {
  const mp_model *m = s->m;
  memset(B, 0, sizeof(double) * (size_t)s->n);
  if (elem < 0 || elem >= m->elems.n) return -1;
  const m_elem *e = &m->elems.v[elem];
  if (e->type != EL_E && e->type != EL_J) return -1;
  int iu = s->var_unk[e->i];
  if (iu >= 0) {
    /* the constitutive row of the source: V - u = 0, or I - u = 0 */
    for (int i = 0; i < s->n; i++)
      if ((s->eqs[i].kind == FEQ_ELEM) && s->eqs[i].index == elem) B[i] = -1;
    return 0;
  }
  /* a J whose through variable is no unknown: u leaves its first node and enters its second */
  if (e->n[0]) B[s->var_unk[m->nodes.v[e->n[0]].v]] += 1;
  if (e->n[1]) B[s->var_unk[m->nodes.v[e->n[1]].v]] -= 1;
  return 0;
}
