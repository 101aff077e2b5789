/* linear.c — linearisation and the section drivers of the linear analyses (analyses.md 3): the
 * operating point, the pencil G + sC with its input column and output rows, the sparse complex
 * solves of *AC, the tables of *AC, *FRE and *TRA, and the console report and pz.txt file of *PZ.
 * The eigenproblems and the partial fractions live in pz.c (see linear.h).
 */
#include "linear.h"

#include <errno.h>
#include <klu.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "analysis.h"
#include "mpsim.h"

#define PI 3.14159265358979323846

static double now_seconds(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* ---- sources -------------------------------------------------------------------------------------- */

typedef struct indep_scan {
  const mp_model *m;
  unsigned char *seen_def;
  int reads_var;
} indep_scan;

static void indep_var(void *user, int var) {
  indep_scan *sc = user;
  const m_var *v = &sc->m->vars.v[var];
  if (v->kind != MV_DEF) {
    sc->reads_var = 1;
    return;
  }
  if (sc->seen_def[v->index]) return;
  sc->seen_def[v->index] = 1;
  x_foreach_var(sc->m->pool, sc->m->defs.v[v->index].x, indep_var, sc);
}

int lin_source_independent(const mp_model *m, int elem) {
  if (elem < 0 || elem >= m->elems.n) return 0;
  const m_elem *e = &m->elems.v[elem];
  if ((e->type != EL_E && e->type != EL_J) || !e->value) return 0;
  indep_scan sc = {m, xcalloc((size_t)m->defs.n + 1, 1), 0};
  x_foreach_var(m->pool, e->value, indep_var, &sc);
  free(sc.seen_def);
  return !sc.reads_var;
}

int lin_default_input(const mp_model *m, const m_section *sec) {
  if (sec->input >= 0) return sec->input;
  int found = -1;
  for (int i = 0; i < m->elems.n; i++)
    if ((m->elems.v[i].type == EL_E || m->elems.v[i].type == EL_J) && lin_source_independent(m, i)) {
      if (found >= 0) return -2;
      found = i;
    }
  return found;
}

/* ---- linearisation -------------------------------------------------------------------------------- */

/* Definitions that are not unknowns are replaced by their bodies (recursively). */
static xnode *expand_def(void *user, int var) {
  mp_system *s = user;
  if (var < 0 || var >= s->m->vars.n) return NULL;
  const m_var *v = &s->m->vars.v[var];
  if (v->kind != MV_DEF || s->var_unk[var] >= 0) return NULL;
  return x_subst(s->pool, s->m->defs.v[v->index].x, expand_def, s);
}

static void collect_var(void *user, int var) { vec_push(*(ivec *)user, var); }

int lin_setup(mp_system *s, const m_section *sec, const m_item *outs, int nout, int input, lin_sys *L,
              mp_diags *d, int quiet, char **msg) {
  (void)sec;
  memset(L, 0, sizeof *L);
  int n = s->n;
  L->s = s;
  L->n = n;
  L->nnz = s->nnz;
  L->input = input;
  L->nout = nout;
  L->outs = outs;
  double *x = xcalloc((size_t)n + 1, sizeof(double));
  if (!s->linear) {
    /* the static operating point at time 0, every source at its value */
    mp_run run = {s, NULL, d, quiet, 0, 0, 0, NULL, 0};
    mp_stats st;
    memset(&st, 0, sizeof st);
    char *m = NULL;
    if (dc_solve(&run, 0, x, &st, &m)) {
      strbuf b = {0};
      sb_printf(&b, "the operating point (static analysis at time 0) failed: %s", m ? m : "no convergence");
      free(m);
      *msg = sb_take(&b);
      free(x);
      return 2;
    }
  }
  L->G = xcalloc((size_t)L->nnz + 1, sizeof(double));
  L->C = xcalloc((size_t)L->nnz + 1, sizeof(double));
  form_jac_split(s, 0, x, NULL, L->G, L->C);
  if (input >= 0) {
    L->B = xcalloc((size_t)n + 1, sizeof(double));
    form_input_vector(s, input, L->B);
  }
  /* output rows: d item/d x_k, and d item/d x'_k as the factor of s */
  form_set(s, 0, x, NULL);
  s->vals[s->src_var] = 1;
  form_eval_outdefs(s, 0);
  xeval ev = {s->vals, 0, NULL, NULL};
  L->c0 = xcalloc((size_t)nout + 1, sizeof(double *));
  L->c1 = xcalloc((size_t)nout + 1, sizeof(double *));
  int rc = 0;
  for (int j = 0; j < nout; j++) {
    L->c0[j] = xcalloc((size_t)n + 1, sizeof(double));
    L->c1[j] = xcalloc((size_t)n + 1, sizeof(double));
    xnode *e = x_subst(s->pool, outs[j].x, expand_def, s);
    ivec vars = {0};
    x_foreach_var(s->pool, e, collect_var, &vars);
    for (int i = 0; i < vars.n && !rc; i++) {
      int v = vars.v[i];
      if (v == s->src_var) continue;
      double val = x_eval(s->pool, x_diff(s->pool, e, v), &ev);
      if (v < s->nvars && s->var_unk[v] >= 0) {
        L->c0[j][s->var_unk[v]] += val;
      } else if (v < s->nvars && s->dvar_unk[v] >= 0) {
        L->c1[j][s->dvar_unk[v]] += val;
      } else if (val != 0) {
        strbuf b = {0}, nm = {0};
        model_var_name(s->m, v, &nm);
        sb_printf(&b, "the output '%s' reads %s, which is not a variable of the linearised system",
                  outs[j].text, sb_str(&nm));
        sb_free(&nm);
        *msg = sb_take(&b);
        rc = 2;
      }
      if (!isfinite(val) && !rc) {
        strbuf b = {0};
        sb_printf(&b, "the output '%s' has no finite derivative at the operating point", outs[j].text);
        *msg = sb_take(&b);
        rc = 2;
      }
    }
    vec_free(vars);
  }
  for (int k = 0; k < L->nnz && !rc; k++)
    if (!isfinite(L->G[k]) || !isfinite(L->C[k])) {
      *msg = xstrdup("the Jacobian is not finite at the operating point");
      rc = 2;
    }
  free(x);
  return rc;
}

void lin_free(lin_sys *L) {
  if (!L) return;
  free(L->G);
  free(L->C);
  free(L->B);
  for (int j = 0; j < L->nout; j++) {
    if (L->c0) free(L->c0[j]);
    if (L->c1) free(L->c1[j]);
  }
  free(L->c0);
  free(L->c1);
  memset(L, 0, sizeof *L);
}

/* ---- sparse complex solves --------------------------------------------------------------------------- */

typedef struct sparse_row {
  int n;
  int *idx;
  double *v0, *v1;
} sparse_row;

int lin_eval(const lin_sys *L, const cplx *sv, int ns, cplx *H, lin_eval_info *info, char **msg) {
  int n = L->n, nnz = L->nnz, nout = L->nout;
  lin_eval_info dummy;
  if (!info) info = &dummy;
  memset(info, 0, sizeof *info);
  if (ns <= 0) return 0;
  if (n == 0 || !L->B) {
    for (int i = 0; i < ns * nout; i++) H[i] = 0;
    info->ndone = ns;
    return 0;
  }
  /* the output rows as sparse lists */
  sparse_row *rows = xcalloc((size_t)nout + 1, sizeof *rows);
  for (int j = 0; j < nout; j++) {
    sparse_row *r = &rows[j];
    r->idx = xmalloc(sizeof(int) * (size_t)(n + 1));
    r->v0 = xmalloc(sizeof(double) * (size_t)(n + 1));
    r->v1 = xmalloc(sizeof(double) * (size_t)(n + 1));
    for (int k = 0; k < n; k++)
      if (L->c0[j][k] != 0 || L->c1[j][k] != 0) {
        r->idx[r->n] = k;
        r->v0[r->n] = L->c0[j][k];
        r->v1[r->n++] = L->c1[j][k];
      }
  }
  klu_common c;
  klu_defaults(&c);
  c.halt_if_singular = 1;
  int *Ap = L->s->colptr, *Ai = L->s->rowind;
  klu_symbolic *sym = klu_analyze(n, Ap, Ai, &c);
  klu_numeric *num = NULL;
  double *Ax = xmalloc(sizeof(double) * 2 * (size_t)(nnz + 1));
  double *b = xmalloc(sizeof(double) * 2 * (size_t)(n + 1));
  double *rr = xmalloc(sizeof(double) * 2 * (size_t)(n + 1)), *wt = xmalloc(sizeof(double) * (size_t)(n + 1));
  double rc_fresh = 0;
  int status = 0;
  for (int i = 0; i < ns && sym; i++) {
    double sr = creal(sv[i]), si = cimag(sv[i]);
    for (int k = 0; k < nnz; k++) {
      Ax[2 * k] = L->G[k] + sr * L->C[k];
      Ax[2 * k + 1] = si * L->C[k];
    }
    int fresh = !num;
    if (num) {
      /* keep the pivot order while it stays sound */
      info->refactors++;
      if (!klu_z_refactor(Ap, Ai, Ax, sym, num, &c) || c.status != KLU_OK || !klu_z_rcond(sym, num, &c) ||
          !(c.rcond > 1e-3 * rc_fresh))
        fresh = 1;
    }
    if (fresh) {
      if (num) klu_z_free_numeric(&num, &c);
      num = klu_z_factor(Ap, Ai, Ax, sym, &c);
      info->factors++;
      if (!num || c.status != KLU_OK || !klu_z_rcond(sym, num, &c) || !(c.rcond > 1e-300)) {
        strbuf sb = {0};
        int col = c.singular_col >= 0 && c.singular_col < n ? c.singular_col : -1;
        sb_printf(&sb, "G + sC is singular at s = %g%+gj (f = %g Hz)", sr, si, si / (2 * PI));
        if (col >= 0) sb_printf(&sb, " (at the unknown %s)", L->s->unk_name[col]);
        *msg = sb_take(&sb);
        status = 2;
        break;
      }
      rc_fresh = c.rcond;
    }
    for (int k = 0; k < n; k++) {
      b[2 * k] = -L->B[k];
      b[2 * k + 1] = 0;
    }
    klu_z_solve(sym, num, n, 1, b, &c);
    {
      /* r = -B - (G + sC) x and the componentwise backward error max |r_i| / (|A||x| + |B|)_i; one
       * step of iterative refinement when it is above rounding (small components of x, such as a
       * current C*s*V at low frequency, then come out to full relative accuracy) */
      for (int k = 0; k < n; k++) {
        rr[2 * k] = -L->B[k];
        rr[2 * k + 1] = 0;
        wt[k] = fabs(L->B[k]);
      }
      for (int j = 0; j < n; j++) {
        double xr = b[2 * j], xi = b[2 * j + 1];
        if (xr == 0 && xi == 0) continue;
        double xa = fabs(xr) + fabs(xi);
        for (int p = Ap[j]; p < Ap[j + 1]; p++) {
          double ar = Ax[2 * p], ai = Ax[2 * p + 1];
          int row = Ai[p];
          rr[2 * row] -= ar * xr - ai * xi;
          rr[2 * row + 1] -= ar * xi + ai * xr;
          wt[row] += (fabs(ar) + fabs(ai)) * xa;
        }
      }
      double berr = 0, wmax = 0;
      for (int k = 0; k < n; k++)
        if (wt[k] > wmax) wmax = wt[k];
      double floor_ = 1e-30 * wmax; /* rows 30 orders below the largest are noise, not accuracy */
      for (int k = 0; k < n; k++) {
        double e = fabs(rr[2 * k]) + fabs(rr[2 * k + 1]);
        if (wt[k] > floor_ && e > berr * wt[k]) berr = e / wt[k];
      }
      if (berr > 1e-14) {
        klu_z_solve(sym, num, n, 1, rr, &c);
        for (int k = 0; k < 2 * n; k++) b[k] += rr[k];
        info->refined++;
      }
    }
    const cplx *X = (const cplx *)(void *)b;
    for (int j = 0; j < nout; j++) {
      const sparse_row *r = &rows[j];
      cplx h = 0;
      for (int q = 0; q < r->n; q++) h += (r->v0[q] + sv[i] * r->v1[q]) * X[r->idx[q]];
      H[(size_t)i * nout + j] = h;
    }
    info->ndone = i + 1;
  }
  if (!sym && !status) {
    *msg = xstrdup("the sparse analysis of G + sC failed");
    status = 2;
  }
  if (num) klu_z_free_numeric(&num, &c);
  if (sym) klu_free_symbolic(&sym, &c);
  free(Ax);
  free(b);
  free(rr);
  free(wt);
  for (int j = 0; j < nout; j++) {
    free(rows[j].idx);
    free(rows[j].v0);
    free(rows[j].v1);
  }
  free(rows);
  return status;
}

int lin_freq_grid(const m_section *sec, double **f) {
  double f1 = sec->f1, f2 = sec->f2;
  int n = sec->npoints;
  if (n <= 0) n = sec->lin ? 51 : (int)ceil(50 * log10(f2 / f1) - 1e-9) + 1;
  if (n < 1) n = 1;
  double *g = xmalloc(sizeof(double) * (size_t)n);
  double l1 = log10(f1), l2 = log10(f2);
  for (int i = 0; i < n; i++) {
    if (n == 1)
      g[i] = f1;
    else if (sec->lin)
      g[i] = f1 + (f2 - f1) * i / (n - 1);
    else
      g[i] = pow(10, l1 + (l2 - l1) * i / (n - 1));
  }
  g[0] = f1;
  if (n > 1) g[n - 1] = f2;
  *f = g;
  return n;
}

/* ---- section drivers --------------------------------------------------------------------------------- */

static void set_status(int *status, int st) {
  if (st == 1)
    *status = 1;
  else if (st >= 2 && *status != 1 && *status < st)
    *status = st;
}

static const char *col_unit(const char *u) { return u && *u ? u : NULL; }

/* The section's OUTPUT items; without OUTPUT every node and signal. */
static m_item *section_outputs(const mp_model *m, const m_section *sec, int *n, arena *a) {
  if (sec->outputs.n) {
    *n = sec->outputs.n;
    return sec->outputs.v;
  }
  int cap = m->nodes.n + m->signals.n + 1, k = 0;
  m_item *it = arena_alloc(a, sizeof(m_item) * (size_t)cap);
  for (int i = 1; i < m->nodes.n; i++)
    it[k++] = (m_item){m->nodes.v[i].name, NULL, x_var(m->pool, m->nodes.v[i].v), m->nodes.v[i].loc};
  for (int i = 0; i < m->signals.n; i++)
    it[k++] = (m_item){m->signals.v[i].name, m->signals.v[i].doc.unit, x_var(m->pool, m->signals.v[i].var),
                       m->signals.v[i].loc};
  *n = k;
  return it;
}

static const char *section_title(int kind) {
  switch (kind) {
    case SEC_AC:
      return "*AC";
    case SEC_PZ:
      return "*PZ";
    case SEC_TRA:
      return "*TRA";
    case SEC_FRE:
      return "*FRE";
    default:
      return "section";
  }
}

/* Frequency-response table: freq, then |item|, dB(item), arg(item) per output, the phase unwrapped
 * along the sweep from its value in (-180, 180] at the first point. */
static void fill_freq_table(mp_table *t, const m_item *outs, int nout, const double *f, int nf,
                            const cplx *H) {
  table_add_col(t, "freq", "Hz");
  strbuf b = {0};
  for (int j = 0; j < nout; j++) {
    b.len = 0;
    sb_printf(&b, "|%s|", outs[j].text);
    table_add_col(t, sb_str(&b), col_unit(outs[j].unit));
    b.len = 0;
    sb_printf(&b, "dB(%s)", outs[j].text);
    table_add_col(t, sb_str(&b), "dB");
    b.len = 0;
    sb_printf(&b, "arg(%s)", outs[j].text);
    table_add_col(t, sb_str(&b), "deg");
  }
  sb_free(&b);
  double *row = xmalloc(sizeof(double) * (size_t)(3 * nout + 1));
  double *prev = xcalloc((size_t)nout + 1, sizeof(double));
  for (int i = 0; i < nf; i++) {
    row[0] = f[i];
    for (int j = 0; j < nout; j++) {
      cplx h = H[(size_t)i * nout + j];
      double mag = cabs(h), ph = carg(h) * 180 / PI;
      if (ph <= -180) ph += 360;
      if (i > 0) ph -= 360 * round((ph - prev[j]) / 360);
      prev[j] = ph;
      row[1 + 3 * j] = mag;
      row[2 + 3 * j] = 20 * log10(mag);
      row[3 + 3 * j] = ph;
    }
    table_add_row(t, row);
  }
  free(row);
  free(prev);
}

static void fail_table(mp_table *t, char *msg, int *status) {
  t->failed = 1;
  t->message = msg;
  set_status(status, 2);
}

/* The sorted order of analyses.md for the report. */
static void fmt_cplx(strbuf *b, cplx z) {
  double re = creal(z), im = cimag(z);
  if (im == 0)
    sb_printf(b, "%.10g", re);
  else
    sb_printf(b, "%.10g %s %.10gj", re, im < 0 ? "-" : "+", fabs(im));
}

static void poly_from_roots(const cplx *r, int n, double lead, double *c) {
  /* c[0..n]: lead * prod (s - r_i), rising powers; complex arithmetic, real parts kept */
  cplx *w = xcalloc((size_t)n + 1, sizeof(cplx));
  w[0] = 1;
  for (int i = 0; i < n; i++) {
    for (int k = i + 1; k >= 1; k--) w[k] = w[k - 1] - r[i] * w[k];
    w[0] = -r[i] * w[0];
  }
  for (int k = 0; k <= n; k++) c[k] = lead * creal(w[k]);
  free(w);
}

/* c[0] + c[1] s + ... + c[n] s^n with 10 significant digits ("s^2", not "1*s^2"). */
static void print_poly(strbuf *b, const double *c, int n) {
  int first = 1;
  for (int k = 0; k <= n; k++) {
    if (c[k] == 0 && n > 0) continue;
    double v = c[k];
    if (!first)
      sb_puts(b, v < 0 ? " - " : " + ");
    else if (v < 0)
      sb_puts(b, "-");
    char num[40];
    snprintf(num, sizeof num, "%.10g", fabs(v));
    int one = strcmp(num, "1") == 0;
    if (k == 0 || !one) sb_puts(b, num);
    if (k >= 1) sb_puts(b, one ? "s" : "*s");
    if (k >= 2) sb_printf(b, "^%d", k);
    first = 0;
  }
  if (first) sb_puts(b, "0");
}

static void pole_info(cplx p, double *fn, double *zeta) {
  double w = cabs(p);
  *fn = w / (2 * PI);
  *zeta = w > 0 ? -creal(p) / w : 1;
}

/* Writes DIR/NAME through a temporary file renamed when complete. Returns 0, or -1 (errno). */
static int write_atomic(const char *dir, const char *name, const char *text, char **path_out) {
  strbuf p = {0}, t = {0};
  const char *sep = dir[0] && dir[strlen(dir) - 1] == '/' ? "" : "/";
  sb_printf(&p, "%s%s%s", dir, sep, name);
  sb_printf(&t, "%s%s.%s.tmpXXXXXX", dir, sep, name);
  char *final = sb_take(&p), *tmp = sb_take(&t);
  int err = 0;
  int fd = mkstemp(tmp);
  if (fd < 0) {
    err = errno;
  } else {
    mode_t mask = umask(0);
    umask(mask);
    fchmod(fd, 0666 & ~mask);
    FILE *f = fdopen(fd, "w");
    if (!f) {
      err = errno;
      close(fd);
    } else {
      fputs(text, f);
      if (ferror(f)) err = errno ? errno : EIO;
      if (fclose(f) != 0 && !err) err = errno ? errno : EIO;
    }
    if (!err && file_commit(tmp, final) != 0) err = errno;
    if (err) unlink(tmp);
  }
  free(tmp);
  if (path_out)
    *path_out = final;
  else
    free(final);
  errno = err;
  return err ? -1 : 0;
}

static int ensure_dir(const char *dir) {
  struct stat st;
  if (stat(dir, &st) == 0) {
    if (S_ISDIR(st.st_mode)) return 0;
    errno = ENOTDIR;
    return -1;
  }
  return mkdir(dir, 0777);
}

/* The *PZ report: console text and the pz.txt file. */
static void pz_report(const run_input *in, mp_diags *d, mp_results *res, const m_section *sec,
                      const lin_sys *L, const lin_pz *P, FILE *out, int *status) {
  const mp_model *m = in->model;
  strbuf con = {0}, fil = {0};
  if (res->title && *res->title) sb_printf(&con, "%s — ", res->title);
  sb_printf(&con, "%d. poles and zeros\n", sec->index);
  sb_printf(&fil, "# mpsim %s: poles and zeros of section %d of %s\n", MPSIM_VERSION, sec->index, m->file);
  if (L->input >= 0) {
    sb_printf(&con, "input: %s (%s)\n", m->elems.v[L->input].name, el_type_names[m->elems.v[L->input].type]);
    sb_printf(&fil, "# input %s\n", m->elems.v[L->input].name);
  }
  sb_printf(&con, "%d poles (finite eigenvalues of the pencil of %d unknowns; %d infinite)\n", P->npoles,
            P->n, P->ninf);
  sb_printf(&con, "%5s  %22s  %22s  %16s  %12s\n", "k", "real", "imag", "fn [Hz]", "zeta");
  sb_printf(&fil, "# %d finite poles; %d infinite eigenvalues of %d; columns: pole K RE IM FN_HZ ZETA\n",
            P->npoles, P->ninf, P->n);
  for (int i = 0; i < P->npoles; i++) {
    double fn, zeta;
    pole_info(P->poles[i], &fn, &zeta);
    sb_printf(&con, "%5d  %22.15g  %22.15g  %16.10g  %12.8g\n", i + 1, creal(P->poles[i]), cimag(P->poles[i]),
              fn, zeta);
    sb_printf(&fil, "pole %d %.17g %.17g %.17g %.17g\n", i + 1, creal(P->poles[i]), cimag(P->poles[i]), fn,
              zeta);
  }
  if (L->input < 0) sb_puts(&con, "no INPUT: poles only\n");
  for (int j = 0; j < P->ntf; j++) {
    const lin_tf *tf = &P->tf[j];
    const char *name = L->outs[j].text;
    sb_printf(&con, "\ntransfer function %s / %s\n", name, m->elems.v[L->input].name);
    sb_printf(&fil, "# transfer function %s / %s\n", name, m->elems.v[L->input].name);
    if (tf->zero) {
      sb_puts(&con, "  identically zero (the output does not see the input)\n");
      sb_printf(&fil, "# %s: identically zero\n", name);
      sb_printf(&fil, "gain %s 0\n", name);
      continue;
    }
    sb_printf(&con, "  %d zeros", tf->nz);
    if (tf->ncancel) sb_printf(&con, " (%d more cancelled with poles)", tf->ncancel);
    sb_puts(&con, "\n");
    for (int i = 0; i < tf->nz; i++) {
      sb_printf(&con, "%5d  %22.15g  %22.15g\n", i + 1, creal(tf->z[i]), cimag(tf->z[i]));
      sb_printf(&fil, "zero %d %.17g %.17g %s\n", i + 1, creal(tf->z[i]), cimag(tf->z[i]), name);
    }
    for (int i = 0; i < tf->ncancel; i++) {
      strbuf a = {0};
      fmt_cplx(&a, tf->cp[i]);
      sb_puts(&a, " with zero ");
      fmt_cplx(&a, tf->cz[i]);
      sb_printf(&con, "  cancelled: pole %s\n", sb_str(&a));
      sb_printf(&fil, "# cancelled %s: pole %.17g %.17g zero %.17g %.17g\n", name, creal(tf->cp[i]),
                cimag(tf->cp[i]), creal(tf->cz[i]), cimag(tf->cz[i]));
      sb_free(&a);
    }
    if (!(tf->fit_err <= 1e-6)) {
      sb_printf(
          &con,
          "  warning: the factored form differs from the direct solution by %.3g (relative): these zeros "
          "are numerically unreliable (ill-conditioned, e.g. of high multiplicity)\n",
          tf->fit_err);
      sb_printf(&fil, "# warning %s: the factored form differs from the direct solution by %.3g (relative)\n",
                name, tf->fit_err);
    }
    sb_printf(&con, "  gain K = %.15g in H = K*prod(s - z)/prod(s - p)\n", tf->K);
    sb_printf(&fil, "gain %s %.17g\n", name, tf->K);
    int deg = tf->nz > tf->np ? tf->nz : tf->np;
    if (deg <= 30 && isfinite(tf->K)) {
      double *num = xcalloc((size_t)tf->nz + 1, sizeof(double)),
             *den = xcalloc((size_t)tf->np + 1, sizeof(double));
      poly_from_roots(tf->z, tf->nz, tf->K, num);
      poly_from_roots(tf->p, tf->np, 1, den);
      strbuf h = {0};
      sb_puts(&h, "  H(s) = (");
      print_poly(&h, num, tf->nz);
      sb_puts(&h, ") / (");
      print_poly(&h, den, tf->np);
      sb_puts(&h, ")\n");
      sb_puts(&con, sb_str(&h));
      sb_free(&h);
      sb_printf(&fil, "num %s", name);
      for (int k = 0; k <= tf->nz; k++) sb_printf(&fil, " %.17g", num[k]);
      sb_puts(&fil, "\nden");
      for (int k = 0; k <= tf->np; k++) sb_printf(&fil, " %.17g", den[k]);
      sb_puts(&fil, "\n");
      free(num);
      free(den);
    } else {
      sb_printf(&con, "  (degree %d: above 30, the polynomials are not printed)\n", deg);
      sb_printf(&fil, "# %s: degree %d above 30, no polynomials\n", name, deg);
    }
  }
  fputs(sb_str(&con), out);
  if (in->outdir) {
    strbuf nm = {0};
    sb_printf(&nm, "%s.%d.pz.txt", res->stem, sec->index);
    char *path = NULL;
    if (ensure_dir(in->outdir) || write_atomic(in->outdir, sb_str(&nm), sb_str(&fil), &path)) {
      mp_loc none = {NULL, 0, 0};
      diag_error(d, none, "cannot write %s: %s", path ? path : in->outdir, strerror(errno));
      set_status(status, 3);
    }
    free(path);
    sb_free(&nm);
  }
  sb_free(&con);
  sb_free(&fil);
}

void lin_section(const run_input *in, mp_diags *d, mp_results *res, int k, FILE *out, int *status) {
  const mp_model *m = in->model;
  const m_section *sec = &m->sections.v[k];
  int kind = sec->kind;
  /* AC, TRA and FRE may leave INPUT to the model's only independent source; PZ without it gives
   * the poles only */
  int input = kind == SEC_PZ ? sec->input : lin_default_input(m, sec);
  if (input >= 0 && !lin_source_independent(m, input)) {
    diag_error(d, sec->loc,
               "INPUT %s: the source's value reads variables of the model; the input of a linear "
               "analysis is an independent source",
               m->elems.v[input].name);
    set_status(status, 1);
    return;
  }
  if (input < 0 && kind != SEC_PZ) {
    diag_error(d, sec->loc,
               "the %s section needs 'INPUT source;': the model has %s independent source (E or J)",
               section_title(kind), input == -2 ? "more than one" : "no");
    set_status(status, 1);
    return;
  }
  if (input < 0) input = -1;
  /* the nominal model's system when the run has it formulated already */
  int own = !in->sys;
  mp_system *s = own ? form_build(m, d) : in->sys;
  if (!s) {
    set_status(status, 1);
    return;
  }
  arena a;
  arena_init(&a);
  int nout;
  m_item *outs = section_outputs(m, sec, &nout, &a);
  if (kind == SEC_PZ && !sec->outputs.n) nout = 0;
  lin_sys L;
  char *msg = NULL;
  double t_start = now_seconds();
  int rc = lin_setup(s, sec, outs, nout, input, &L, d, in->quiet, &msg);
  mp_table *t = NULL;
  if (kind == SEC_AC || kind == SEC_FRE) {
    t = table_new(sec->index, kind == SEC_AC ? "ac" : "fre",
                  kind == SEC_AC ? "frequency response" : "frequency characteristic (from poles and zeros)");
    vec_push(res->tables, t);
  } else if (kind == SEC_TRA) {
    t = table_new(sec->index, "tra",
                  sec->impulse ? "impulse response (inverse Laplace transform)"
                               : "step response (inverse Laplace transform)");
    vec_push(res->tables, t);
  }
  if (rc) {
    if (t) {
      fail_table(t, msg, status);
    } else {
      diag_error(d, sec->loc, "%s", msg);
      free(msg);
      set_status(status, 2);
    }
    goto done;
  }
  if (kind == SEC_AC) {
    double *f;
    int nf = lin_freq_grid(sec, &f);
    cplx *sv = xmalloc(sizeof(cplx) * (size_t)nf),
         *H = xcalloc((size_t)nf * (size_t)(nout + 1), sizeof(cplx));
    for (int i = 0; i < nf; i++) sv[i] = 2 * PI * f[i] * I;
    double t0 = now_seconds();
    lin_eval_info info;
    int st = lin_eval(&L, sv, nf, H, &info, &msg);
    t->stats.wall_seconds = now_seconds() - t0;
    t->stats.factorizations = info.factors + info.refactors;
    fill_freq_table(t, outs, nout, f, info.ndone, H);
    if (st) fail_table(t, msg, status);
    free(f);
    free(sv);
    free(H);
    goto done;
  }
  /* PZ, TRA and FRE: poles and zeros */
  lin_pz P;
  rc = lin_pz_compute(&L, &P, &msg);
  if (rc) {
    if (t) {
      fail_table(t, msg, status);
    } else {
      diag_error(d, sec->loc, "section %d: %s", sec->index, msg);
      free(msg);
      set_status(status, 2);
    }
    lin_pz_free(&P);
    goto done;
  }
  for (int j = 0; j < P.ntf && kind != SEC_PZ; j++)
    if (!(P.tf[j].fit_err <= 1e-6))
      diag_warning(d, sec->loc,
                   "the poles and zeros of %s reproduce the direct solution only to %.3g (relative): "
                   "its zeros are ill-conditioned and this section's result for it is unreliable",
                   outs[j].text, P.tf[j].fit_err);
  if (kind == SEC_PZ) {
    pz_report(in, d, res, sec, &L, &P, out, status);
  } else if (kind == SEC_FRE) {
    double *f;
    int nf = lin_freq_grid(sec, &f);
    cplx *H = xcalloc((size_t)nf * (size_t)(nout + 1), sizeof(cplx));
    for (int i = 0; i < nf; i++)
      for (int j = 0; j < nout; j++) H[(size_t)i * nout + j] = lin_tf_eval(&P.tf[j], 2 * PI * f[i] * I);
    fill_freq_table(t, outs, nout, f, nf, H);
    t->stats.wall_seconds = now_seconds() - t_start;
    free(f);
    free(H);
  } else if (kind == SEC_TRA) {
    int n = sec->npoints > 0 ? sec->npoints : 100;
    lin_resp *R = xcalloc((size_t)nout + 1, sizeof(lin_resp));
    strbuf b = {0};
    if (res->title && *res->title) sb_printf(&b, "%s — ", res->title);
    sb_printf(&b, "%d. %s response to a unit %s of %s:\n", sec->index, sec->impulse ? "impulse" : "step",
              sec->impulse ? "impulse" : "step", m->elems.v[input].name);
    table_add_col(t, "time", "s");
    for (int j = 0; j < nout; j++) {
      lin_resp_build(&P.tf[j], sec->impulse, &R[j]);
      table_add_col(t, outs[j].text, col_unit(outs[j].unit));
      sb_printf(&b, "  %s(t) = ", outs[j].text);
      lin_resp_print(&R[j], &b);
      sb_puts(&b, "\n");
      if (R[j].improper)
        sb_printf(&b, "  (%s: the transform is improper; derivatives of delta(t) are left out)\n",
                  outs[j].text);
      else if (R[j].delta != 0)
        sb_printf(&b, "  (%s: the delta(t) term is left out of the table)\n", outs[j].text);
    }
    fputs(sb_str(&b), out);
    sb_free(&b);
    double *row = xmalloc(sizeof(double) * (size_t)(nout + 1));
    for (int i = 0; i <= n; i++) {
      double tt = sec->t0 + (sec->tf - sec->t0) * i / n;
      row[0] = tt;
      for (int j = 0; j < nout; j++) row[1 + j] = lin_resp_eval(&R[j], tt);
      table_add_row(t, row);
    }
    free(row);
    for (int j = 0; j < nout; j++) lin_resp_free(&R[j]);
    free(R);
    t->stats.wall_seconds = now_seconds() - t_start;
  }
  lin_pz_free(&P);
done:
  lin_free(&L);
  arena_free(&a);
  if (own) form_free(s);
}
