/* test_linear.c — unit tests of the linear analyses (src/linear.c, src/pz.c; analyses.md 3):
 *
 *   - on every m7_* case and t6_3: the frequency response by the sparse complex solve (AC) equals
 *     the one evaluated from poles, zeros and gain (FRE) to 1e-9 relative, for every section's
 *     OUTPUT/INPUT pair, on the section's grid (0.01 to 100 Hz for *PZ and *TRA);
 *   - the step response by partial fractions (TRA) equals the transient analysis of the same
 *     model within the transient's tolerance (mass-spring-damper with its integrator, L-R-C
 *     circuit driven by an E, the course's four-element example of table 6.3);
 *   - the poles of the chain of N masses (m = 1, k = 100, b = 0.5, bench/gen_chain.py) for N = 1,
 *     3, 10, 100 equal the eigenvalues of its state matrix [[0, I], [-K, -B]] computed here with
 *     LAPACK's dgeev, independently of the formulation (plus the integrator's pole 0);
 *   - the pieces: the frequency grid, the default INPUT, the missing-INPUT error, the pz.txt file,
 *     cancellation of an unobservable mode, phase unwrapping, repeated poles in TRA, lin_gen_eig's
 *     infinite eigenvalues, linearisation of a nonlinear model at its operating point.
 *
 * Run from the repository root: the course cases are read from "tests/cases".
 */
#include <complex.h>
#include <lapacke.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "analysis.h"
#include "linear.h"
#include "test.h"

#define PI 3.14159265358979323846

/* ---- fixtures --------------------------------------------------------------------------------- */

typedef struct fix {
  mp_diags d;
  arena a;
  ast_file *f;
  mp_model *m;
  mp_system *s;
  elab_opts o;
} fix;

static int fix_src(fix *x, mp_source *src) {
  memset(&x->o, 0, sizeof x->o);
  x->f = src ? parse_source(src, 0, &x->a, &x->d) : NULL;
  x->m = x->f && !x->d.nerrors ? elab_model(x->f, &x->o, &x->d) : NULL;
  x->s = x->m ? form_build(x->m, &x->d) : NULL;
  if (!x->s) diag_print(&x->d, stderr);
  return x->s != NULL;
}

static int fix_text(fix *x, const char *text) {
  diag_init(&x->d);
  arena_init(&x->a);
  return fix_src(x, diag_add_source(&x->d, "unit_mem/t.dyn", text, strlen(text)));
}

static int fix_file(fix *x, const char *path) {
  diag_init(&x->d);
  arena_init(&x->a);
  return fix_src(x, diag_read_source(&x->d, path));
}

static void fix_free(fix *x) {
  form_free(x->s);
  model_free(x->m);
  arena_free(&x->a);
  diag_free(&x->d);
}

/* lin_setup for section k with its OUTPUTs and its (default) input. */
static int setup(fix *x, int k, lin_sys *L) {
  const m_section *sec = &x->m->sections.v[k];
  char *msg = NULL;
  int in = lin_default_input(x->m, sec);
  int rc = lin_setup(x->s, sec, sec->outputs.v, sec->outputs.n, in, L, &x->d, 1, &msg);
  if (rc) fprintf(stderr, "lin_setup: %s\n", msg);
  free(msg);
  return rc;
}

/* ---- AC = FRE on the course cases -------------------------------------------------------------- */

static const char *const linear_cases[] = {
    "m7_1_translational",    "m7_2_rotational", "m7_3_lrc_circuit",
    "m7_4_seismograph",      "m7_5_two_tanks",  "m7_6_multivariable",
    "m7_7_rotary_to_linear", "m7_8_gear_train", "t6_3_extended_nodal",
};

static void test_ac_equals_fre(void) {
  int npairs = 0;
  for (size_t c = 0; c < sizeof linear_cases / sizeof *linear_cases; c++) {
    char path[256];
    snprintf(path, sizeof path, "tests/cases/%s.dyn", linear_cases[c]);
    fix x;
    CHECK(fix_file(&x, path));
    if (!x.s) {
      fix_free(&x);
      continue;
    }
    for (int k = 0; k < x.m->sections.n; k++) {
      const m_section *sec = &x.m->sections.v[k];
      if (sec->kind == SEC_TR || !sec->outputs.n || lin_default_input(x.m, sec) < 0) continue;
      lin_sys L;
      CHECK(setup(&x, k, &L) == 0);
      double *f;
      m_section grid = *sec;
      if (sec->kind != SEC_AC && sec->kind != SEC_FRE) {
        grid.f1 = 0.01;
        grid.f2 = 100;
        grid.npoints = 41;
        grid.lin = 0;
      }
      int nf = lin_freq_grid(&grid, &f);
      cplx *sv = malloc(sizeof(cplx) * (size_t)nf), *H = calloc((size_t)nf * (size_t)L.nout, sizeof(cplx));
      for (int i = 0; i < nf; i++) sv[i] = 2 * PI * f[i] * I;
      char *msg = NULL;
      lin_eval_info info;
      CHECK(lin_eval(&L, sv, nf, H, &info, &msg) == 0 && info.ndone == nf);
      CHECK(info.factors >= 1 && info.factors + info.refactors >= nf);
      lin_pz P;
      CHECK(lin_pz_compute(&L, &P, &msg) == 0);
      double worst = 0;
      for (int j = 0; j < L.nout && P.ntf == L.nout; j++, npairs++)
        for (int i = 0; i < nf; i++) {
          cplx ac = H[(size_t)i * L.nout + j], fre = lin_tf_eval(&P.tf[j], sv[i]);
          double rel = cabs(ac - fre) / cabs(ac);
          if (rel > worst) worst = rel;
        }
      if (!(worst <= 1e-9))
        fprintf(stderr, "%s section %d: AC and FRE differ by %.3g relative\n", path, k + 1, worst);
      CHECK(worst <= 1e-9);
      for (int j = 0; j < P.ntf; j++) CHECK(P.tf[j].fit_err <= 1e-9); /* no warning on these */
      lin_pz_free(&P);
      free(msg);
      free(f);
      free(sv);
      free(H);
      lin_free(&L);
    }
    fix_free(&x);
  }
  CHECK(npairs >= 15); /* every case took part */
}

/* ---- TRA = TR ---------------------------------------------------------------------------------- */

/* Section 1 is a *TR with PRINT(n) of the outputs of section 2, a *TRA for the unit step of the
 * source whose value is 1 in the transient. */
static void tra_vs_tr(const char *name, const char *text, double reltol) {
  fix x;
  CHECK(fix_text(&x, text));
  if (!x.s) {
    fix_free(&x);
    return;
  }
  const m_section *tr = &x.m->sections.v[0], *tra = &x.m->sections.v[1];
  mp_run run = {x.s, ls_new(x.s->n, x.s->colptr, x.s->rowind), &x.d, 1, 0, 0, 0, NULL, 0};
  item_prog *ip = items_compile(x.s, tr->print.v, tr->print.n);
  mp_table *t = table_new(1, "tr", "transient");
  table_add_col(t, "time", "s");
  for (int i = 0; i < tr->print.n; i++) table_add_col(t, tr->print.v[i].text, NULL);
  CHECK(tran_run(&run, tr, ip, t, NULL, NULL) == 0);
  lin_sys L;
  CHECK(setup(&x, 1, &L) == 0);
  lin_pz P;
  char *msg = NULL;
  CHECK(lin_pz_compute(&L, &P, &msg) == 0);
  int nr = table_rows(t), nc = t->cols.n;
  for (int j = 0; j < tra->outputs.n && j < tr->print.n; j++) {
    lin_resp R;
    lin_resp_build(&P.tf[j], 0, &R);
    double peak = 0, worst = 0;
    for (int r = 0; r < nr; r++) peak = fmax(peak, fabs(t->data.v[(size_t)r * nc + 1 + j]));
    for (int r = 0; r < nr; r++) {
      double tt = t->data.v[(size_t)r * nc], y = t->data.v[(size_t)r * nc + 1 + j];
      worst = fmax(worst, fabs(lin_resp_eval(&R, tt) - y));
    }
    if (!(worst <= reltol * peak))
      fprintf(stderr, "%s: TRA and TR of %s differ by %.3g (peak %.3g)\n", name, tra->outputs.v[j].text,
              worst, peak);
    CHECK(peak > 0);
    CHECK(worst <= reltol * peak);
    lin_resp_free(&R);
  }
  lin_pz_free(&P);
  free(msg);
  lin_free(&L);
  items_free(ip);
  ls_free(run.ls);
  free(t->label);
  for (int i = 0; i < t->cols.n; i++) {
    free(t->cols.v[i].text);
    free(t->cols.v[i].unit);
  }
  vec_free(t->cols);
  vec_free(t->data);
  free(t->message);
  free(t);
  fix_free(&x);
}

static void test_tra_equals_tr(void) {
  tra_vs_tr(
      "mass-spring-damper",
      "*: m7_1 with a unit source value\n*SYSTEM;\nm = 2; b = 4; k = 50;\n"
      "force > J A = 1;\nmass > C A = m;\ndamper > G A = b;\nspring > L A = 1/k;\nBI > @Int A,y;\n"
      "*TR; TR 0 5; PRINT(200) y, A, I.spring;\n*TRA; INPUT force; OUTPUT y, A, I.spring; TRA 0 5 20;\n",
      2e-5);
  tra_vs_tr(
      "L-R-C",
      "*: m7_3\n*SYSTEM;\nei > E n1 = 1;\ncoil > L n1-n2 = 0.1;\nres > R n2-n3 = 10;\ncond > C n3 = 1m;\n"
      "*TR; TR 0 0.15; PRINT(150) n3, I.coil, n2;\n*TRA; INPUT ei; OUTPUT n3, I.coil, n2; TRA 0 0.15 30;\n",
      2e-5);
  tra_vs_tr("table 6.3",
            "*: t6_3\n*SYSTEM;\nsrc > J M = 1;\ncap > C M = 1;\nind > L M-N = 0.5;\ncon > G N = 2;\n"
            "*TR; TR 0 10; PRINT(100) M, N, I.ind;\n*TRA; INPUT src; OUTPUT M, N, I.ind; TRA 0 10 20;\n",
            2e-5);
}

/* ---- the chain of masses --------------------------------------------------------------------------- */

static char *chain_text(int n) {
  strbuf b = {0};
  sb_printf(&b, "*: chain of %d masses\n*SYSTEM;\nm = 1; k = 100; b = 0.5; F0 = 1;\n", n);
  const char *prev = "0";
  char node[32], pbuf[32];
  for (int i = 1; i <= n; i++) {
    snprintf(node, sizeof node, "A%d", i);
    sb_printf(&b, "m%d > C %s = m;\n", i, node);
    if (i == 1)
      sb_printf(&b, "k%d > L %s = 1/k;\nb%d > G %s = b;\n", i, node, i, node);
    else
      sb_printf(&b, "k%d > L %s-%s = 1/k;\nb%d > G %s-%s = b;\n", i, node, prev, i, node, prev);
    snprintf(pbuf, sizeof pbuf, "%s", node);
    prev = pbuf;
  }
  sb_printf(&b, "F > J %s = -F0;\nBI > @Int %s, x%d;\n*PZ; INPUT F; OUTPUT x%d; PZ;\n", prev, prev, n, n);
  return sb_take(&b);
}

static void test_chain_poles(void) {
  static const int sizes[] = {1, 3, 10, 100};
  for (size_t q = 0; q < sizeof sizes / sizeof *sizes; q++) {
    int N = sizes[q], n = 2 * N;
    char *text = chain_text(N);
    fix x;
    CHECK(fix_text(&x, text));
    free(text);
    if (!x.s) {
      fix_free(&x);
      continue;
    }
    lin_sys L;
    CHECK(setup(&x, 0, &L) == 0);
    lin_pz P;
    char *msg = NULL;
    CHECK(lin_pz_compute(&L, &P, &msg) == 0);
    CHECK(P.npoles == n + 1);
    CHECK(P.ninf == P.n - P.npoles);
    /* the reference: [[0, I], [-K, -B]] with K = k T, B = b T, T tridiagonal (2, -1), last diagonal 1 */
    double *A = calloc((size_t)n * n, sizeof(double));
    for (int i = 0; i < N; i++) {
      A[(size_t)(N + i) * n + i] = 1;
      double dg = i < N - 1 ? 2 : 1;
      A[(size_t)i * n + N + i] = -100 * dg;
      A[(size_t)(N + i) * n + N + i] = -0.5 * dg;
      if (i > 0) {
        A[(size_t)(i - 1) * n + N + i] = 100;
        A[(size_t)(N + i - 1) * n + N + i] = 0.5;
      }
      if (i < N - 1) {
        A[(size_t)(i + 1) * n + N + i] = 100;
        A[(size_t)(N + i + 1) * n + N + i] = 0.5;
      }
    }
    double *wr = malloc(sizeof(double) * (size_t)n), *wi = malloc(sizeof(double) * (size_t)n);
    CHECK(LAPACKE_dgeev(LAPACK_COL_MAJOR, 'N', 'N', n, A, n, wr, wi, NULL, 1, NULL, 1) == 0);
    /* every reference eigenvalue (and 0) against the nearest pole not yet used */
    unsigned char *used = calloc((size_t)P.npoles + 1, 1);
    double worst = 0;
    int missing = 0;
    for (int i = 0; i <= n; i++) {
      cplx ref = i < n ? wr[i] + wi[i] * I : 0;
      int best = -1;
      for (int k = 0; k < P.npoles; k++)
        if (!used[k] && (best < 0 || cabs(P.poles[k] - ref) < cabs(P.poles[best] - ref))) best = k;
      if (best < 0) {
        missing++;
        continue;
      }
      used[best] = 1;
      worst = fmax(worst, cabs(P.poles[best] - ref) / fmax(1, cabs(ref)));
    }
    if (!(worst <= 1e-9)) fprintf(stderr, "chain %d: poles differ from dgeev's by %.3g relative\n", N, worst);
    CHECK(missing == 0);
    CHECK(worst <= 1e-9);
    /* the ordering of analyses.md */
    int ordered = 1;
    for (int k = 1; k < P.npoles; k++) ordered &= lin_cplx_cmp(&P.poles[k - 1], &P.poles[k]) <= 0;
    CHECK(ordered);
    /* x_N / F: the gain is the high-frequency limit -1/s^2 (the force is -I.F on a unit mass) */
    CHECK(P.ntf == 1);
    if (P.ntf == 1) {
      CHECK_NEAR(P.tf[0].K, -1, 0, 1e-7);
      CHECK(P.tf[0].np - P.tf[0].nz == 2);
    }
    free(used);
    free(wr);
    free(wi);
    free(A);
    free(msg);
    lin_pz_free(&P);
    lin_free(&L);
    fix_free(&x);
  }
}

/* ---- pieces ------------------------------------------------------------------------------------------ */

static void test_grid(void) {
  m_section s;
  memset(&s, 0, sizeof s);
  s.f1 = 1;
  s.f2 = 100;
  double *f;
  int n = lin_freq_grid(&s, &f);
  CHECK(n == 101); /* 50 per decade + 1 */
  CHECK(f[0] == 1 && f[50] == 10 && f[100] == 100);
  free(f);
  s.f1 = 0.1;
  s.f2 = 10;
  s.npoints = 21;
  n = lin_freq_grid(&s, &f);
  CHECK(n == 21 && f[0] == 0.1 && f[10] == 1 && f[20] == 10);
  free(f);
  s.f1 = 0.5;
  s.f2 = 2; /* 30.1 per ... rounds up */
  s.npoints = 0;
  n = lin_freq_grid(&s, &f);
  CHECK(n == (int)ceil(50 * log10(4.0)) + 1);
  free(f);
  s.lin = 1;
  s.f1 = 0;
  s.f2 = 10;
  s.npoints = 11;
  n = lin_freq_grid(&s, &f);
  CHECK(n == 11 && f[0] == 0 && f[5] == 5 && f[10] == 10);
  free(f);
}

static void test_default_input(void) {
  fix x;
  CHECK(
      fix_text(&x,
               "*: two sources\n*SYSTEM;\nsa > J A = 1;\nsb > E B = 2*time;\nc1 > C A = 1;\ng1 > G A-B = 1;\n"
               "se > J B = I.sb;\n*AC; OUTPUT A; AC 1 10;\n"));
  if (x.m) {
    CHECK(lin_source_independent(x.m, 0));
    CHECK(lin_source_independent(x.m, 1));  /* time is allowed */
    CHECK(!lin_source_independent(x.m, 4)); /* controlled by I.b */
    CHECK(lin_default_input(x.m, &x.m->sections.v[0]) == -2);
    /* the section cannot run: a model error, exit status 1 */
    mp_results res;
    memset(&res, 0, sizeof res);
    res.stem = xstrdup("t");
    run_input in = {.ast = x.f, .eopts = &x.o, .model = x.m};
    int status = 0;
    FILE *out = fopen("/dev/null", "w");
    int before = x.d.nerrors;
    lin_section(&in, &x.d, &res, 0, out, &status);
    fclose(out);
    CHECK(status == 1);
    CHECK(x.d.nerrors == before + 1);
    results_free(&res);
  }
  fix_free(&x);
  CHECK(fix_text(
      &x, "*: one source\n*SYSTEM;\nsa > J A = 1;\nc1 > C A = 1;\ng1 > G A = 1;\n*AC; OUTPUT A; AC 1 10;\n"));
  if (x.m) CHECK(lin_default_input(x.m, &x.m->sections.v[0]) == 0);
  fix_free(&x);
}

static char *slurp(const char *path) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  strbuf b = {0};
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) sb_putn(&b, buf, n);
  fclose(f);
  return sb_take(&b);
}

/* m7_1 through lin_section: the pz.txt lines, the tables and their columns. */
static void test_sections_m71(void) {
  fix x;
  CHECK(fix_file(&x, "tests/cases/m7_1_translational.dyn"));
  if (!x.m) {
    fix_free(&x);
    return;
  }
  char dir[] = "/tmp/mpsim-test-linear-XXXXXX";
  CHECK(mkdtemp(dir) != NULL);
  mp_results res;
  memset(&res, 0, sizeof res);
  res.stem = xstrdup("m7_1_translational");
  run_input in = {.ast = x.f, .eopts = &x.o, .model = x.m, .outdir = dir, .quiet = 1};
  int status = 0;
  FILE *out = fopen("/dev/null", "w");
  for (int k = 1; k < x.m->sections.n; k++) lin_section(&in, &x.d, &res, k, out, &status);
  fclose(out);
  CHECK(status == 0);
  CHECK(res.tables.n == 3); /* ac, tra, fre */
  if (res.tables.n == 3) {
    const mp_table *ac = res.tables.v[0], *tra = res.tables.v[1], *fre = res.tables.v[2];
    CHECK_STR(ac->kind, "ac");
    CHECK_STR(tra->kind, "tra");
    CHECK_STR(fre->kind, "fre");
    CHECK(ac->cols.n == 4 && table_rows(ac) == 21);
    if (ac->cols.n == 4) {
      CHECK_STR(ac->cols.v[0].text, "freq");
      CHECK_STR(ac->cols.v[1].text, "|y|");
      CHECK_STR(ac->cols.v[2].text, "dB(y)");
      CHECK_STR(ac->cols.v[3].text, "arg(y)");
      /* at 1 Hz: -1/(m s^2 + b s + k) */
      cplx s = 2 * PI * I, h = -1 / (2 * s * s + 4 * s + 50);
      CHECK_NEAR(ac->data.v[10 * 4 + 1], cabs(h), 0, 1e-12);
      CHECK_NEAR(ac->data.v[10 * 4 + 2], 20 * log10(cabs(h)), 1e-12, 0);
      CHECK_NEAR(ac->data.v[10 * 4 + 3], carg(h) * 180 / PI, 1e-10, 0);
      for (int i = 0; i < 21 * 4; i++) CHECK_NEAR(fre->data.v[i], ac->data.v[i], 1e-9, 1e-9);
    }
    CHECK(table_rows(tra) == 21 && tra->cols.n == 2);
    if (table_rows(tra) == 21) {
      /* y(t) = -(1/k)[1 - exp(-t)(cos wd t + sin(wd t)/wd)] */
      double wd = sqrt(24), tt = tra->data.v[2 * 8];
      CHECK_NEAR(tt, 2, 1e-15, 0);
      CHECK_NEAR(tra->data.v[2 * 8 + 1], -(1 - exp(-tt) * (cos(wd * tt) + sin(wd * tt) / wd)) / 50, 1e-15,
                 1e-12);
    }
  }
  char path[128];
  snprintf(path, sizeof path, "%s/m7_1_translational.3.pz.txt", dir);
  char *txt = slurp(path);
  CHECK(txt != NULL);
  if (txt) {
    CHECK(strstr(txt, "\npole 1 0 0 0 1\n") != NULL);
    CHECK(strstr(txt, "\npole 2 -1 -4.89897948556635") != NULL);
    CHECK(strstr(txt, "\npole 3 -1 4.89897948556635") != NULL);
    CHECK(strstr(txt, "\nzero ") == NULL); /* the zero at 0 cancels the integrator's pole */
    CHECK(strstr(txt, "\n# cancelled y: pole 0 0 zero ") != NULL);
    CHECK(strstr(txt, "\ngain y -0.49999999999999") != NULL || strstr(txt, "\ngain y -0.5") != NULL);
    CHECK(strstr(txt, "\nnum y -0.5") != NULL || strstr(txt, "\nnum y -0.49999999999999") != NULL);
    CHECK(strstr(txt, "\nden 25") != NULL);
    free(txt);
    unlink(path);
  }
  rmdir(dir);
  CHECK(access(dir, F_OK) != 0); /* nothing else was left there (no temporary file) */
  results_free(&res);
  fix_free(&x);
}

/* Three masses: the phase of the far mass falls by more than 360 degrees, unwrapped point to point. */
static void test_unwrap(void) {
  char *text = chain_text(3);
  strbuf b = {0};
  sb_puts(&b, text);
  free(text);
  sb_puts(&b, "*AC; INPUT F; OUTPUT A1; AC 0.01 10 301;\n");
  fix x;
  CHECK(fix_text(&x, sb_str(&b)));
  sb_free(&b);
  if (!x.m) {
    fix_free(&x);
    return;
  }
  mp_results res;
  memset(&res, 0, sizeof res);
  res.stem = xstrdup("t");
  run_input in = {.ast = x.f, .eopts = &x.o, .model = x.m, .quiet = 1};
  int status = 0;
  FILE *out = fopen("/dev/null", "w");
  lin_section(&in, &x.d, &res, 1, out, &status);
  fclose(out);
  CHECK(status == 0 && res.tables.n == 1);
  if (res.tables.n == 1) {
    const mp_table *t = res.tables.v[0];
    int nr = table_rows(t), ok = 1;
    double first = t->data.v[3], last = t->data.v[(size_t)(nr - 1) * 4 + 3];
    for (int i = 1; i < nr; i++)
      ok &= fabs(t->data.v[(size_t)i * 4 + 3] - t->data.v[(size_t)(i - 1) * 4 + 3]) < 180;
    CHECK(ok);
    CHECK(first > -180 && first <= 180);
    /* three lightly damped modes below 10 Hz: the phase falls by more than a full turn */
    CHECK(last - first < -360);
  }
  results_free(&res);
  fix_free(&x);
}

/* An unobservable mode cancels; a repeated pole gives t*exp terms in TRA. */
static void test_cancel_and_repeated(void) {
  /* two identical first-order systems in parallel driven by one source: the output sees only
   * their sum, so H = 2/(s + 1) has one pole of the two at -1 */
  fix x;
  CHECK(fix_text(&x,
                 "*: two tanks\n*SYSTEM;\nsrc > E U = 1;\nr1 > G U-P = 1;\nc1 > C P = 1;\n"
                 "r2 > G U-Q = 1;\nc2 > C Q = 1;\nY = P + Q;\n*PZ; INPUT src; OUTPUT Y; PZ;\n"
                 "*TRA; INPUT src; OUTPUT P; TRA 0 5 10;\n"));
  if (x.s) {
    lin_sys L;
    CHECK(setup(&x, 0, &L) == 0);
    lin_pz P;
    char *msg = NULL;
    CHECK(lin_pz_compute(&L, &P, &msg) == 0);
    CHECK(P.npoles == 2);
    if (P.npoles == 2) {
      CHECK_NEAR(creal(P.poles[0]), -1, 1e-12, 0);
      CHECK_NEAR(creal(P.poles[1]), -1, 1e-12, 0);
    }
    CHECK(P.ntf == 1);
    if (P.ntf == 1) {
      CHECK(P.tf[0].np == 1 && P.tf[0].nz == 0 && P.tf[0].ncancel == 1);
      CHECK_NEAR(P.tf[0].K, 2, 0, 1e-12);
    }
    lin_pz_free(&P);
    lin_free(&L);
    free(msg);
  }
  fix_free(&x);
  /* two first-order lags in series: (1/(s+1))^2, step response 1 - (1 + t) e^-t */
  CHECK(fix_text(&x,
                 "*: two lags\n*SYSTEM;\nsrc > E U = 1;\nr1 > G U-P = 1;\nc1 > C P = 1;\n"
                 "j > J Q = -V.P;\nr2 > G Q = 1;\nc2 > C Q = 1;\n*TRA; INPUT src; OUTPUT Q; TRA 0 5 10;\n"));
  if (x.s) {
    lin_sys L;
    CHECK(setup(&x, 0, &L) == 0);
    lin_pz P;
    char *msg = NULL;
    CHECK(lin_pz_compute(&L, &P, &msg) == 0);
    CHECK(P.ntf == 1);
    if (P.ntf == 1) {
      lin_resp R;
      lin_resp_build(&P.tf[0], 0, &R);
      double worst = 0;
      for (double t = 0; t <= 5; t += 0.25)
        worst = fmax(worst, fabs(lin_resp_eval(&R, t) - (1 - (1 + t) * exp(-t))));
      CHECK(worst < 1e-9);
      strbuf sb = {0};
      lin_resp_print(&R, &sb);
      CHECK(strstr(sb_str(&sb), "*t*exp(-1*t)") != NULL);
      sb_free(&sb);
      lin_resp_free(&R);
      lin_resp_build(&P.tf[0], 1, &R); /* impulse: t e^-t */
      worst = 0;
      for (double t = 0; t <= 5; t += 0.25) worst = fmax(worst, fabs(lin_resp_eval(&R, t) - t * exp(-t)));
      CHECK(worst < 1e-9);
      lin_resp_free(&R);
    }
    lin_pz_free(&P);
    lin_free(&L);
    free(msg);
  }
  fix_free(&x);
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return x < y ? -1 : x > y;
}

static void test_gen_eig(void) {
  /* det(A - l B) with B singular: eigenvalues 2 and 3, one infinite */
  double A[9] = {2, 0, 0, 0, 3, 0, 0, 0, 1}, B[9] = {1, 0, 0, 0, 1, 0, 0, 0, 0};
  cplx ev[3];
  int sing = 0;
  int k = lin_gen_eig(3, A, B, ev, &sing);
  CHECK(k == 2 && !sing);
  if (k == 2) {
    double a = creal(ev[0]), b = creal(ev[1]);
    CHECK_NEAR(fmin(a, b), 2, 1e-12, 0);
    CHECK_NEAR(fmax(a, b), 3, 1e-12, 0);
  }
  /* a singular pencil */
  double A2[4] = {1, 0, 0, 0}, B2[4] = {1, 0, 0, 0};
  k = lin_gen_eig(2, A2, B2, ev, &sing);
  CHECK(sing);

  /* both LAPACK back ends of lapack.c (the reference one up to order 400, LAPACKE beyond): an
   * upper triangular A with diagonal 1..n and B = I, rotated by a dense orthogonal
   * Householder reflection Q = I - 2 v v'/v'v (A -> Q A Q, B -> Q B Q = I) */
  for (int n = 5; n <= 450; n += 445) {
    size_t nn = (size_t)n * (size_t)n;
    double *T = calloc(nn, sizeof(double)), *Q = calloc(nn, sizeof(double)), *W = calloc(nn, sizeof(double));
    double *An = calloc(nn, sizeof(double)), *Bn = calloc(nn, sizeof(double)), vv = 0;
    double *v = calloc((size_t)n, sizeof(double));
    cplx *e = calloc((size_t)n, sizeof(cplx));
    for (int i = 0; i < n; i++) {
      v[i] = 1.0 + 0.37 * i;
      vv += v[i] * v[i];
      for (int j = i; j < n; j++) T[i + (size_t)j * n] = i == j ? i + 1 : 0.01 * (j - i);
    }
    for (int i = 0; i < n; i++)
      for (int j = 0; j < n; j++) Q[i + (size_t)j * n] = (i == j) - 2 * v[i] * v[j] / vv;
    for (int i = 0; i < n; i++) /* W = T Q */
      for (int j = 0; j < n; j++) {
        double a = 0;
        for (int l = 0; l < n; l++) a += T[i + (size_t)l * n] * Q[l + (size_t)j * n];
        W[i + (size_t)j * n] = a;
      }
    for (int i = 0; i < n; i++) /* An = Q W, Bn = I */
      for (int j = 0; j < n; j++) {
        double a = 0;
        for (int l = 0; l < n; l++) a += Q[i + (size_t)l * n] * W[l + (size_t)j * n];
        An[i + (size_t)j * n] = a;
        Bn[i + (size_t)j * n] = i == j;
      }
    k = lin_gen_eig(n, An, Bn, e, &sing);
    CHECK(k == n && !sing);
    double *re = calloc((size_t)n, sizeof(double)), maxim = 0;
    for (int i = 0; i < k; i++) {
      re[i] = creal(e[i]);
      maxim = fmax(maxim, fabs(cimag(e[i])));
    }
    qsort(re, (size_t)k, sizeof(double), cmp_double);
    double maxerr = 0;
    for (int i = 0; i < k; i++) maxerr = fmax(maxerr, fabs(re[i] - (i + 1)));
    CHECK_NEAR(maxerr, 0, 1e-8 * n, 0);
    CHECK_NEAR(maxim, 0, 1e-8 * n, 0);
    free(T), free(Q), free(W), free(An), free(Bn), free(v), free(e), free(re);
  }
}

/* A nonlinear conductance I = (1 + V^2) V fed by 2: the operating point V = 1, dI/dV = 4. PZ without
 * INPUT gives the poles only, even with one independent source. */
static void test_nonlinear(void) {
  fix x;
  CHECK(fix_text(&x,
                 "*: nonlinear conductance\n*SYSTEM;\nsrc > J A = -2;\ng1 > G A = 1 + V.A^2;\nc1 > C A = 1;\n"
                 "*PZ; OUTPUT A; PZ;\n*AC; OUTPUT A; AC 1 10 2;\n"));
  if (!x.m) {
    fix_free(&x);
    return;
  }
  CHECK(!x.s->linear);
  mp_results res;
  memset(&res, 0, sizeof res);
  res.stem = xstrdup("t");
  run_input in = {.ast = x.f, .eopts = &x.o, .model = x.m, .quiet = 1};
  int status = 0;
  FILE *out = tmpfile();
  lin_section(&in, &x.d, &res, 0, out, &status);
  lin_section(&in, &x.d, &res, 1, out, &status);
  CHECK(status == 0);
  rewind(out);
  char buf[4096];
  size_t nb = fread(buf, 1, sizeof buf - 1, out);
  buf[nb] = 0;
  fclose(out);
  CHECK(strstr(buf, "no INPUT: poles only") != NULL);
  CHECK(strstr(buf, "transfer function") == NULL);
  CHECK(res.tables.n == 1);
  if (res.tables.n == 1 && table_rows(res.tables.v[0]) == 2) {
    const double *row = res.tables.v[0]->data.v;
    for (int i = 0; i < 2; i++) {
      cplx sv = 2 * PI * row[4 * i] * I, h = -1 / (sv + 4);
      CHECK_NEAR(row[4 * i + 1], cabs(h), 0, 1e-9);
      CHECK_NEAR(row[4 * i + 3], carg(h) * 180 / PI, 1e-7, 0);
    }
  }
  results_free(&res);
  lin_sys L;
  CHECK(setup(&x, 1, &L) == 0);
  lin_pz P;
  char *msg = NULL;
  CHECK(lin_pz_compute(&L, &P, &msg) == 0);
  CHECK(P.npoles == 1);
  if (P.npoles == 1) CHECK_NEAR(creal(P.poles[0]), -4, 1e-9, 0);
  CHECK(P.ntf == 1);
  if (P.ntf == 1) CHECK_NEAR(P.tf[0].K, -1, 0, 1e-9);
  lin_pz_free(&P);
  lin_free(&L);
  free(msg);
  fix_free(&x);
}

int main(void) {
  test_grid();
  test_gen_eig();
  test_default_input();
  test_ac_equals_fre();
  test_tra_equals_tr();
  test_chain_poles();
  test_sections_m71();
  test_unwrap();
  test_cancel_and_repeated();
  test_nonlinear();
  return test_summary("test_linear");
}
