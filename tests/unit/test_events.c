/* test_events.c — unit tests of the state-event handling of the transient analysis (src/tran.c,
 * analyses.md section 2): event location, rows at events, re-initialisation after an event and
 * the chattering guard, each on a small model with a closed-form answer.
 *
 * Every model goes through the internal pipeline the program uses (parse_source, elab_model,
 * form_build, ls_new, tran_run into a table_new table); the table's rows and event_times, its
 * statistics and the warnings in the diagnostics list are then compared with the closed forms.
 *
 * Tolerances, stated per test:
 *  - event times: the spec locates an event to 1e-12*(tf - t0) on the interpolant; where the
 *    solution is linear in t (every BDF order integrates it exactly) or the run is made accurate
 *    with OPT rtol, an event time is checked to 1e-9 relative;
 *  - states integrated exactly (piecewise linear in t): 1e-9 relative (+ 1e-12 absolute);
 *  - states integrated at the default rtol 1e-6: 1e-5 to 1e-4 of their peak, as the test says.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "analysis.h"
#include "test.h"

/* ---- running a model through the internal API ------------------------------------------------- */

typedef struct evrun {
  mp_diags d;
  arena a;
  ast_file *f;
  mp_model *m;
  mp_system *s;
  mp_run r;
  item_prog *ip;
  mp_table *t;
  int rc;          /* tran_run's result; -1: the model did not parse, elaborate or formulate */
  double wall;     /* seconds spent in tran_run, measured here */
} evrun;

static double wall_now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* Runs the first analysis section (a *TR with PRINT) of the problem text, or with text NULL of
 * the problem file path. */
static int slide_sets; /* mp_run.slide_sets of the runs (0: the default cache of sliding-mode systems) */

static const char *sweep_name; /* mp_run.sweep_name and sweep_value of the runs */
static double sweep_value;

static int ev_run_src(evrun *x, const char *text, const char *path) {
  memset(x, 0, sizeof *x);
  x->rc = -1;
  diag_init(&x->d);
  arena_init(&x->a);
  mp_source *src = text ? diag_add_source(&x->d, "unit_mem/ev.dyn", text, strlen(text)) : diag_read_source(&x->d, path);
  if (!src) {
    fprintf(stderr, "  (cannot read %s)\n", path);
    return -1;
  }
  x->f = parse_source(src, 0, &x->a, &x->d);
  if (x->d.nerrors) goto fail;
  elab_opts o;
  memset(&o, 0, sizeof o);
  x->m = elab_model(x->f, &o, &x->d);
  if (!x->m || x->m->sections.n < 1) goto fail;
  x->s = form_build(x->m, &x->d);
  if (!x->s) goto fail;
  x->r = (mp_run){x->s, ls_new(x->s->n, x->s->colptr, x->s->rowind), &x->d, 0, 0, 0, 0, NULL, 0};
  x->r.slide_sets = slide_sets;
  x->r.sweep_name = sweep_name;
  x->r.sweep_value = sweep_value;
  const m_section *sec = &x->m->sections.v[0];
  x->ip = items_compile(x->s, sec->print.v, sec->print.n);
  x->t = table_new(1, "tr", "transient analysis");
  table_add_col(x->t, "time", "s");
  for (int i = 0; i < sec->print.n; i++) table_add_col(x->t, sec->print.v[i].text, NULL);
  double w0 = wall_now();
  x->rc = tran_run(&x->r, sec, x->ip, x->t, NULL, NULL);
  x->wall = wall_now() - w0;
  if (x->rc && x->t->message) fprintf(stderr, "  (tran_run failed: %s)\n", x->t->message);
  return x->rc;
fail:
  diag_print(&x->d, stderr);
  return -1;
}

static int ev_run(evrun *x, const char *text) { return ev_run_src(x, text, NULL); }

static void ev_free(evrun *x) {
  if (x->t) table_free(x->t);
  items_free(x->ip);
  if (x->r.ls) ls_free(x->r.ls);
  if (x->s) form_free(x->s);
  if (x->m) model_free(x->m);
  arena_free(&x->a);
  diag_free(&x->d);
}

static int nrows(const evrun *x) { return x->t ? table_rows(x->t) : 0; }

/* Column c (0 = time) of row r. */
static double cell(const evrun *x, int r, int c) {
  if (!x->t || r < 0 || r >= nrows(x) || c < 0 || c >= x->t->cols.n) return NAN;
  return x->t->data.v[(size_t)r * (size_t)x->t->cols.n + (size_t)c];
}

/* The last row at time tt (within 1e-9 of the run), i.e. the right limit at an event; -1 when none. */
static int row_at(const evrun *x, double tt) {
  int k = -1;
  double T = fabs(cell(x, nrows(x) - 1, 0) - cell(x, 0, 0));
  for (int r = 0; r < nrows(x); r++)
    if (fabs(cell(x, r, 0) - tt) <= 1e-9 * (T > 0 ? T : 1)) k = r;
  return k;
}

/* The number of rows at time tt (two at an event, one elsewhere). */
static int rows_at(const evrun *x, double tt) {
  int k = 0;
  double T = fabs(cell(x, nrows(x) - 1, 0) - cell(x, 0, 0));
  for (int r = 0; r < nrows(x); r++)
    if (fabs(cell(x, r, 0) - tt) <= 1e-9 * (T > 0 ? T : 1)) k++;
  return k;
}

/* Value of column c at time tt (the right limit at an event). */
static double val(const evrun *x, double tt, int c) { return cell(x, row_at(x, tt), c); }

static int nevents(const evrun *x) { return x->t ? x->t->event_times.n : 0; }
static double event_t(const evrun *x, int k) { return k < nevents(x) ? x->t->event_times.v[k] : NAN; }

static int ndiags_with(const evrun *x, int severity, const char *sub) {
  int k = 0;
  for (int i = 0; i < x->d.list.n; i++)
    if (x->d.list.v[i].severity == severity && strstr(x->d.list.v[i].msg, sub)) k++;
  return k;
}

static int nwarnings_with(const evrun *x, const char *sub) { return ndiags_with(x, DIAG_WARNING, sub); }

/* ---- event location ------------------------------------------------------------------------------ */

/* A crossing inside a step. (1) x' = -1 from x = sqrt(1/2): x is linear, so every BDF order is
 * exact and the crossing of x > 0 at t = sqrt(1/2), which is no grid point, no breakpoint and no
 * natural step end, is located to 1e-12*T: checked to 1e-9 relative. (2) A free fall
 * x'' = -g from x = h0 crosses x = 0 at sqrt(2 h0/g) = 0.45152364098573; below 0 the gravity is
 * switched off, so the mass coasts at -sqrt(2 g h0). With OPT rtol = 1e-10 the integration error
 * of the curved path is far below 1e-9 of the event time, which is checked to 1e-9 relative.
 * (3) The same with OPT atol = 1e-14 as well: a smaller atol may not move the start, so the free
 * velocity starts at exactly 0 (the row at t0, to 1e-15) and the event time is the same. */
static void test_crossing_in_step(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = -1;\n"
                      "BI2 y = (x > 0);\n"
                      "*TR; TR 0 1; IC x = 0.70710678118654752;\n"
                      "PRINT(10) x, y;\n");
  CHECK(rc == 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), sqrt(0.5), 0, 1e-9);
  /* y = integral of (x > 0) = min(t, sqrt(1/2)): exact (piecewise constant integrand) */
  CHECK_NEAR(val(&x, 0.5, 2), 0.5, 1e-12, 1e-9);
  CHECK_NEAR(val(&x, 1.0, 2), sqrt(0.5), 1e-12, 1e-9);
  CHECK_NEAR(val(&x, 1.0, 1), sqrt(0.5) - 1, 1e-12, 1e-9);
  ev_free(&x);

  const double g = 9.81, h0 = 1, ts = sqrt(2 * h0 / g), vs = -sqrt(2 * g * h0);
  rc = ev_run(&x, "*SYSTEM;\n"
                  "g = 9.81; h0 = 1;\n"
                  "BI1 v = -g*(x > 0);\n"
                  "BI2 x = v;\n"
                  "*TR; TR 0 1; IC x = h0; OPT rtol = 1e-10;\n"
                  "PRINT(10) x, v;\n");
  CHECK(rc == 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), ts, 0, 1e-9);
  /* before: x = h0 - g t^2/2; after: x = vs (t - ts), v = vs (tolerance 1e-8 of the 4.4 m/s
   * speed and of the 1 m height at rtol 1e-10) */
  CHECK_NEAR(val(&x, 0.3, 1), h0 - g * 0.09 / 2, 1e-8, 0);
  CHECK_NEAR(val(&x, 0.3, 2), -g * 0.3, 4.4e-8, 0);
  CHECK_NEAR(val(&x, 1.0, 1), vs * (1 - ts), 1e-8, 0);
  CHECK_NEAR(val(&x, 1.0, 2), vs, 4.4e-8, 0);
  ev_free(&x);

  rc = ev_run(&x, "*SYSTEM;\n"
                  "g = 9.81; h0 = 1;\n"
                  "BI1 v = -g*(x > 0);\n"
                  "BI2 x = v;\n"
                  "*TR; TR 0 1; IC x = h0; OPT rtol = 1e-10, atol = 1e-14;\n"
                  "PRINT(10) x, v;\n");
  CHECK(rc == 0);
  CHECK_NEAR(cell(&x, 0, 2), 0, 1e-15, 0);   /* v at t0: the given zero state, not -g*h */
  CHECK_NEAR(cell(&x, 0, 1), h0, 1e-15, 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), ts, 0, 1e-9);
  CHECK_NEAR(val(&x, 0.3, 2), -g * 0.3, 4.4e-8, 0);
  ev_free(&x);

  /* the same free fall at the default tolerances (rtol 1e-6): the event time is limited by the
   * integration error of x near the crossing, below 1e-6 relative */
  rc = ev_run(&x, "*SYSTEM;\n"
                  "g = 9.81; h0 = 1;\n"
                  "BI1 v = -g*(x > 0);\n"
                  "BI2 x = v;\n"
                  "*TR; TR 0 1; IC x = h0;\n"
                  "PRINT(10) x, v;\n");
  CHECK(rc == 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), ts, 0, 1e-6);
  CHECK_NEAR(val(&x, 1.0, 2), vs, 1e-5, 0);
  ev_free(&x);
}

/* Two switching functions that cross 1e-4 s apart, both inside one step of a linear run (x = t,
 * integrated exactly; the steps grow to hmax = T/10 = 1 s): x > 5.3 and 2*x > 10.6002 cross at
 * t = 5.3 and 5.3001. Both must be found, in order (event times to 1e-9 relative), and the
 * integrals of the two comparisons are exact: y1(10) = 4.7, y2(10) = 4.6999 (1e-9 relative). */
static void test_two_crossings_in_one_step(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = 1;\n"
                      "BI2 y1 = (x > 5.3);\n"
                      "BI3 y2 = (2*x > 10.6002);\n"
                      "*TR; TR 0 10;\n"
                      "PRINT(10) x, y1, y2;\n");
  CHECK(rc == 0);
  CHECK(nevents(&x) == 2);
  CHECK_NEAR(event_t(&x, 0), 5.3, 0, 1e-9);
  CHECK_NEAR(event_t(&x, 1), 5.3001, 0, 1e-9);
  CHECK(event_t(&x, 0) < event_t(&x, 1));
  CHECK_NEAR(val(&x, 10, 2), 4.7, 1e-12, 1e-9);
  CHECK_NEAR(val(&x, 10, 3), 4.6999, 1e-12, 1e-9);
  CHECK_NEAR(val(&x, 6, 2), 0.7, 1e-12, 1e-9);
  CHECK_NEAR(val(&x, 6, 3), 0.6999, 1e-12, 1e-9);
  ev_free(&x);
}

/* Tangent touches: x = sin t (x'' = -x from x = 0, x' = 1) touches 1 at pi/2 + 2 pi k without
 * crossing it, and (x - 0.5)^2 touches 0 at every x = 0.5 without changing sign; abs(x - 1) has
 * its kink exactly where x touches 1. None of these may break the run (no failure, no storm of
 * events): y' = (x >= 1) stays 0 up to at most the integration error (|y| < 1e-6 over 10 s),
 * z' = ((x - 0.5)^2 > 0) gives z = t exactly but for isolated points (1e-9 relative), and
 * w' = abs(x - 1) = 1 - sin t gives w(10) = 10 - (1 - cos 10) = 9 + cos 10; x and w at the
 * default rtol 1e-6 (tolerance 1e-4 of the peaks, 1.6 periods). */
static void test_tangent_touch(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = v;\n"
                      "BI2 v = -x;\n"
                      "BI3 y = (x >= 1);\n"
                      "BI4 z = ((x - 0.5)^2 > 0);\n"
                      "BI5 w = abs(x - 1);\n"
                      "*TR; TR 0 10; IC v = 1;\n"
                      "PRINT(100) x, y, z, w;\n");
  CHECK(rc == 0);
  CHECK(nrows(&x) >= 101);
  CHECK(nevents(&x) <= 10);
  CHECK(fabs(val(&x, 10, 2)) < 1e-6);
  CHECK_NEAR(val(&x, 10, 3), 10, 1e-12, 1e-9);
  CHECK_NEAR(val(&x, 10, 1), sin(10.0), 1e-4, 0);
  CHECK_NEAR(val(&x, 10, 4), 9 + cos(10.0), 1e-3, 0);
  CHECK_NEAR(val(&x, 1.6, 1), sin(1.6), 1e-4, 0);
  ev_free(&x);
}

/* An event exactly at a PRINT(n) grid point: x' = 1 from x = -0.5 crosses 0 at t = 0.5 = grid
 * point 5 of PRINT(10). The table has 12 rows: the two at t = 0.5 hold the left limit
 * (u = (x > 0) = 0) and then the right limit (u = 1), x = 0 in both (to 1e-9: x is linear). */
static void test_event_at_grid_point(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = 1;\n"
                      "BI2 y = (x > 0);\n"
                      "u = (x > 0);\n"
                      "*TR; TR 0 1; IC x = -0.5;\n"
                      "PRINT(10) x, y, u;\n");
  CHECK(rc == 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), 0.5, 0, 1e-9);
  CHECK(nrows(&x) == 12);
  CHECK(rows_at(&x, 0.5) == 2);
  CHECK(rows_at(&x, 0.4) == 1);
  CHECK(rows_at(&x, 0.6) == 1);
  int r = row_at(&x, 0.5) - 1; /* the left limit, then r + 1 the right one */
  CHECK(r == 5);
  CHECK(cell(&x, r, 0) == cell(&x, r + 1, 0));
  CHECK(cell(&x, r, 0) == 0.5);
  CHECK(cell(&x, r, 3) == 0);
  CHECK(cell(&x, r + 1, 3) == 1);
  CHECK_NEAR(cell(&x, r, 1), 0, 1e-9, 0);
  CHECK_NEAR(cell(&x, r + 1, 1), 0, 1e-9, 0);
  /* the grid times: t0 + i*T/n, ascending */
  for (int i = 0; i + 1 < nrows(&x); i++) CHECK(cell(&x, i, 0) <= cell(&x, i + 1, 0));
  CHECK(cell(&x, 3, 0) == 0.3);
  CHECK_NEAR(val(&x, 1, 2), 0.5, 1e-12, 1e-9);
  ev_free(&x);
}

/* An event at t0. (1) x' = 1 from x = 0: at t0 the argument of (x > 0) is exactly 0 and its
 * first nonzero derivative is positive, so the comparison takes the branch 1 at t0 (analyses.md
 * 2: "at t0 each comparison takes the branch given by ... its first nonzero derivative, whatever
 * its rounded value"): y' = (x > 0) = 1 from the start, y = t, VD.y = 1 and u = 1 already in the
 * row at t0. (2) The same for a comparison of time, (time > 0) at t0 = 0 (a breakpoint at t0). */
static void test_event_at_t0(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = 1;\n"
                      "BI2 y = (x > 0);\n"
                      "u = (x > 0);\n"
                      "*TR; TR 0 1;\n"
                      "PRINT(10) x, y, u, VD.y;\n");
  CHECK(rc == 0);
  CHECK_NEAR(val(&x, 0.1, 2), 0.1, 1e-12, 1e-9);
  CHECK_NEAR(val(&x, 1.0, 2), 1.0, 1e-12, 1e-9);
  CHECK_NEAR(cell(&x, 0, 4), 1, 1e-9, 0); /* VD.y at t0 */
  CHECK(cell(&x, 0, 3) == 1);             /* u at t0: the right limit */
  CHECK(val(&x, 0.5, 3) == 1);
  ev_free(&x);

  rc = ev_run(&x, "*SYSTEM;\n"
                  "BI1 y = (time > 0);\n"
                  "u = (time > 0);\n"
                  "*TR; TR 0 1;\n"
                  "PRINT(10) y, u, VD.y;\n");
  CHECK(rc == 0);
  CHECK_NEAR(val(&x, 1.0, 1), 1.0, 1e-12, 1e-9);
  CHECK_NEAR(cell(&x, 0, 3), 1, 1e-9, 0);
  CHECK(cell(&x, 0, 2) == 1);
  ev_free(&x);
}

/* ---- re-initialisation ------------------------------------------------------------------------ */

/* Impulse-free: a mass (m = 1, v0 = 2 from x = 0) reaches x = 1 at t = 0.5 and closes a switch
 * onto a massless node S that hangs on a damper d = 2 to the reference. Before, S carries no
 * force (V.S = 0); after, V.S = B and m v' = -d v. Nothing jumps but algebraic unknowns: the
 * velocity is continuous (left and right limit 2 to 1e-9), the damper force jumps 0 -> d*v0 = 4,
 * then v = 2 exp(-(t - 0.5)/tau), tau = m/d = 0.5 s, x = 1 + v0 tau (1 - exp(-(t - 0.5)/tau))
 * (default rtol 1e-6: tolerance 1e-5 of the 2 m/s and of the 1.5 m). The event time is exact
 * (x linear before it): 1e-9 relative. */
static void test_reinit_impulse_free(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "m = 1; d = 2;\n"
                      "MASS > C B = m;\n"
                      "S1 S-B = xB >= 1;\n"
                      "DAMPER > G S = d;\n"
                      "BI > @Int B, xB;\n"
                      "*TR; TR 0 2; IC B = 2;\n"
                      "PRINT(20) xB, B, S, I.DAMPER;\n");
  CHECK(rc == 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), 0.5, 0, 1e-9);
  CHECK(rows_at(&x, 0.5) == 2);
  int r = row_at(&x, 0.5) - 1;
  CHECK_NEAR(cell(&x, r, 2), 2, 0, 1e-9);     /* B, left limit */
  CHECK_NEAR(cell(&x, r + 1, 2), 2, 0, 1e-9); /* B, right limit: no jump */
  CHECK_NEAR(cell(&x, r, 3), 0, 1e-9, 0); /* S open: at rest */
  CHECK_NEAR(cell(&x, r, 4), 0, 1e-9, 0);
  /* S closed: moves with B, the damper pulls with d*B. The right-limit values of algebraic
   * unknowns may come from the re-initialisation step h = 1e-9*T after the event: they may
   * differ by h*|B'| = 2e-9*4 = 8e-9 from those at te; tolerance 1e-8 (5e-9 relative) */
  CHECK_NEAR(cell(&x, r + 1, 3), 2, 1e-8, 0);
  CHECK_NEAR(cell(&x, r + 1, 4), 4, 2e-8, 0);
  for (int k = 1; k <= 3; k++) {
    double t = 0.5 + 0.5 * k, e = exp(-(t - 0.5) / 0.5);
    CHECK_NEAR(val(&x, t, 2), 2 * e, 2e-5, 0);
    CHECK_NEAR(val(&x, t, 1), 1 + 2 * 0.5 * (1 - e), 1.5e-5, 0);
  }
  ev_free(&x);
}

/* Impulsive: two free masses m1 = 2 (A, v = 3 from x = 0) and m2 = 3 (B, v = -1) are joined by a
 * switch that closes when A reaches x = 1 (t = 1/3, exact: x linear), a plastic impact. The
 * momentum p = m1 A + m2 B = 3 is the same in the left and the right limit (1e-9 relative), both
 * velocities jump to p/(m1 + m2) = 0.6 (1e-9 relative) and stay there, so xA(1) = 1 + 0.6*2/3 =
 * 1.4 (1e-9). The same with the switch closed by time (time >= 0.4: a breakpoint, velocities
 * 3 and -1 before, 0.6 after). */
static void test_reinit_impulsive(void) {
  static const char *conds[2] = {"xA >= 1", "time >= 0.4"};
  static const double tc[2] = {1.0 / 3, 0.4};
  for (int k = 0; k < 2; k++) {
    char text[800];
    snprintf(text, sizeof text,
             "*SYSTEM;\n"
             "m1 = 2; m2 = 3;\n"
             "MA > C A = m1;\n"
             "MB > C B = m2;\n"
             "S1 A-B = %s;\n"
             "BIA > @Int A, xA;\n"
             "BIB > @Int B, xB;\n"
             "p = m1*A + m2*B;\n"
             "*TR; TR 0 1; IC A = 3, B = -1, xB = 2;\n"
             "PRINT(30) xA, A, B, p;\n",
             conds[k]);
    evrun x;
    int rc = ev_run(&x, text);
    CHECK(rc == 0);
    CHECK(nevents(&x) == 1);
    CHECK_NEAR(event_t(&x, 0), tc[k], 0, 1e-9);
    CHECK(rows_at(&x, tc[k]) == 2);
    int r = row_at(&x, tc[k]) - 1;
    CHECK_NEAR(cell(&x, r, 4), 3, 0, 1e-9);     /* momentum, left limit */
    CHECK_NEAR(cell(&x, r + 1, 4), 3, 0, 1e-9); /* momentum, right limit */
    CHECK_NEAR(cell(&x, r, 2), 3, 0, 1e-9);
    CHECK_NEAR(cell(&x, r, 3), -1, 0, 1e-9);
    CHECK_NEAR(cell(&x, r + 1, 2), 0.6, 0, 1e-9);
    CHECK_NEAR(cell(&x, r + 1, 3), 0.6, 0, 1e-9);
    CHECK_NEAR(val(&x, 1, 2), 0.6, 0, 1e-9);
    CHECK_NEAR(val(&x, 1, 3), 0.6, 0, 1e-9);
    CHECK_NEAR(val(&x, 1, 4), 3, 0, 1e-9);
    CHECK_NEAR(val(&x, 1, 1), 3 * tc[k] + 0.6 * (1 - tc[k]), 1e-9, 1e-9);
    ev_free(&x);
  }
}

/* Impulsive with a smooth force acting: A (m1 = 2, v = 1 from x = 0) is pushed by F = 6 N and
 * strikes B (m2 = 3, at rest at x = 1) at te = (sqrt 7 - 1)/3, speed sqrt 7; they stick. The
 * smooth force adds nothing over the zero duration of the impact, so the momentum is
 * p(t) = 2 + F t before and after the impact alike (whatever te is), and the common velocity is
 * p/(m1 + m2): p(1) = 8, A(1) = B(1) = 1.6. Exact re-initialisation keeps p to rounding; a
 * re-initialisation step of length h adds F*h (1.2e-8 for h = 1e-9*T = 2e-9 s, 1.5e-9 of
 * p(1)): checked to 1e-8 relative. The event time (x quadratic, default rtol 1e-6) to 1e-6. */
static void test_reinit_impulsive_with_force(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "m1 = 2; m2 = 3; F = 6;\n"
                      "MA > C A = m1;\n"
                      "MB > C B = m2;\n"
                      "FA > J A = -F;\n"
                      "S1 A-B = xA >= 1;\n"
                      "BIA > @Int A, xA;\n"
                      "BIB > @Int B, xB;\n"
                      "p = m1*A + m2*B;\n"
                      "*TR; TR 0 2; IC A = 1, xB = 1;\n"
                      "PRINT(20) xA, A, B, p;\n");
  const double te = (sqrt(7.0) - 1) / 3, pe = 2 * sqrt(7.0);
  CHECK(rc == 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), te, 0, 1e-6);
  CHECK_NEAR(2 + 6 * te, pe, 0, 1e-15); /* the closed forms agree */
  CHECK_NEAR(val(&x, 0.5, 4), 2 + 6 * 0.5, 0, 1e-9);
  CHECK_NEAR(val(&x, 1.0, 4), 8, 0, 1e-8);
  CHECK_NEAR(val(&x, 1.0, 2), 1.6, 0, 1e-8);
  CHECK_NEAR(val(&x, 1.0, 3), 1.6, 0, 1e-8);
  CHECK_NEAR(val(&x, 2.0, 4), 14, 0, 1e-8);
  ev_free(&x);
}

/* ---- the chattering guard ----------------------------------------------------------------------- */

/* x' = -sgn(x) from x = 1: x = 1 - t reaches 0 at t = 1, where the right-hand side points back
 * at 0 from both sides (a sliding mode: the Filippov solution stays at x = 0, sgn(x) replaced by
 * its equivalent value 0). The run follows it: x = 1 - t up to t = 1 (linear: 1e-9), then
 * |x| < 1e-6 to t_end = 2 with the run succeeding; one event (the entry, at t = 1 to 1e-9), one
 * warning naming the discontinuous expression and the time, no chattering, no crawl (fewer than
 * 2000 steps, under 2 s). */
static void test_sliding_mode_followed(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = -sgn(x);\n"
                      "*TR; TR 0 2; IC x = 1;\n"
                      "PRINT(20) x;\n");
  CHECK(rc == 0);
  CHECK(x.t && !x.t->failed);
  CHECK(x.t && x.t->stats.steps < 2000);
  CHECK(x.wall < 2.0);
  CHECK_NEAR(val(&x, 0.5, 1), 0.5, 1e-9, 0);
  CHECK_NEAR(val(&x, 0.9, 1), 0.1, 1e-9, 0);
  CHECK(nrows(&x) == 22); /* 21 grid points, two rows at the event t = 1 */
  CHECK(rows_at(&x, 1.0) == 2);
  double worst = 0;
  for (int r = 0; r < nrows(&x); r++)
    if (cell(&x, r, 0) >= 1.0 && row_at(&x, cell(&x, r, 0)) == r && !(fabs(cell(&x, r, 1)) <= worst))
      worst = fabs(cell(&x, r, 1));
  CHECK(worst < 1e-6);
  CHECK_NEAR(val(&x, 2.0, 1), 0, 1e-6, 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), 1.0, 1e-9, 0);
  CHECK(nwarnings_with(&x, "sliding mode from time 1:") == 1);
  CHECK(nwarnings_with(&x, "'sgn(x)'") == 1);
  CHECK(nwarnings_with(&x, "chattering") == 0);
  CHECK(x.t && x.t->slides.n == 1 && strcmp(x.t->slides.v[0].text, "sgn(x)") == 0);
  CHECK(x.t && x.t->slides.n == 1 && fabs(x.t->slides.v[0].from - 1) <= 1e-9 && isnan(x.t->slides.v[0].to));
  ev_free(&x);
}

/* A relay with feedback that makes it slide, written with comparisons: x' = (x < 0) - (x > 0)
 * from x = -0.5, i.e. x' = 1 below 0 and -1 above. x = t - 0.5 reaches 0 at t = 0.5 (exact:
 * 1e-9) and stays there (|x| < 1e-6 to t = 1): the comparisons take the equivalent values 1/2. */
static void test_sliding_mode_comparisons(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = (x < 0) - (x > 0);\n"
                      "*TR; TR 0 1; IC x = -0.5;\n"
                      "PRINT(10) x;\n");
  CHECK(rc == 0);
  CHECK_NEAR(val(&x, 0.3, 1), -0.2, 1e-9, 0);
  CHECK(nevents(&x) == 1);
  CHECK_NEAR(event_t(&x, 0), 0.5, 1e-9, 0);
  CHECK_NEAR(val(&x, 0.6, 1), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 1.0, 1), 0, 1e-6, 0);
  CHECK(nwarnings_with(&x, "sliding mode") == 1);
  ev_free(&x);
}

/* Leaving the surface: m v' = F(t) - R0 sgn(v) with m = 1, R0 = 2, v(0) = 0 and F = 4 sin(t).
 * The block sticks (v = 0, friction F: sigma = F/R0 = 2 sin(t)) until F reaches R0 at
 * t1 = asin(1/2) = pi/6, where sigma reaches 1 from inside; then it slips with
 * v = 4 (1 - cos t)... precisely v(t) = -4 (cos t - cos t1) - 2 (t - t1) while v > 0. Checked: the
 * exit event at pi/6 (sigma = 2 sin t is integrated with the states; 1e-6), v = 0 while stuck
 * (1e-9), v at t = 1 against the closed form (1e-5: rtol 1e-6 on a curved path), the note of
 * the end. */
static void test_sliding_mode_leaves(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "m = 1; R0 = 2;\n"
                      "MASS > C Bx = m;\n"
                      "R > J Bx = R0*sgn(Bx);\n"
                      "F > J Bx = -4*sin(time);\n"
                      "*TR; TR 0 1;\n"
                      "PRINT(10) Bx, I.R;\n");
  const double t1 = asin(0.5);
  CHECK(rc == 0);
  CHECK(nevents(&x) == 2); /* the entry at t = 0+ (v = 0, |F| < R0) and the exit */
  CHECK_NEAR(event_t(&x, nevents(&x) - 1), t1, 1e-6, 0);
  CHECK_NEAR(val(&x, 0.3, 1), 0, 1e-9, 0);
  CHECK_NEAR(val(&x, 0.3, 2), 4 * sin(0.3), 1e-6, 0); /* the friction balances F while stuck */
  CHECK_NEAR(val(&x, 1.0, 1), -4 * (cos(1.0) - cos(t1)) - 2 * (1.0 - t1), 1e-5, 0);
  CHECK_NEAR(val(&x, 1.0, 2), 2, 1e-9, 0);
  int notes = 0;
  for (int i = 0; i < x.d.list.n; i++)
    if (x.d.list.v[i].severity == DIAG_NOTE && strstr(x.d.list.v[i].msg, "sliding mode on 'sgn(Bx)' ends")) notes++;
  CHECK(notes == 1);
  /* the table's record: one sliding mode, from 0 to pi/6 */
  CHECK(x.t && x.t->slides.n == 1);
  CHECK(x.t && x.t->slides.n == 1 && x.t->slides.v[0].from == 0 && fabs(x.t->slides.v[0].to - t1) <= 1e-6);
  ev_free(&x);
}

/* Stick, slip, stick, slip: m v' = 2.5 sin(t) - R0 sgn(v), m = 1, R0 = 2, v(0) = 0, over 20 s (a
 * longer run: the start on the surface must not depend on the run's length). Stuck until
 * 2.5 sin t = 2 at t1 = asin(0.8); then v = 2.5 (cos t1 - cos t) - 2 (t - t1) until it returns
 * to 0 at ts (the root, found here by bisection), where |F| < R0 and the block sticks again until
 * F = -R0 at pi + t1. Event times to 1e-6, the stick ts to 2e-6 (it ends a curved phase
 * integrated at rtol 1e-6: its error is that of v there, a few 1e-6 over |v'(ts)| = 1.37 m/s^2;
 * measured 3.9e-7 to 1.0e-6 as the restart steps change), v = 0 while stuck (1e-6), seven
 * sliding phases in the table's record (the motion repeats every pi). */
static void test_sliding_mode_repeats(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "m = 1; R0 = 2;\n"
                      "MASS > C Bx = m;\n"
                      "R > J Bx = R0*sgn(Bx);\n"
                      "F > J Bx = -2.5*sin(time);\n"
                      "*TR; TR 0 20;\n"
                      "PRINT(200) Bx, I.R;\n");
  const double PI = 3.14159265358979323846, t1 = asin(0.8);
  double lo = t1 + 0.5, hi = PI; /* v(lo) > 0 > v(hi) */
  for (int k = 0; k < 200; k++) {
    double mid = 0.5 * (lo + hi);
    if (2.5 * (cos(t1) - cos(mid)) - 2 * (mid - t1) > 0) lo = mid;
    else hi = mid;
  }
  const double ts = lo;
  CHECK(rc == 0);
  CHECK(nevents(&x) >= 4);
  CHECK_NEAR(event_t(&x, 0), 0, 1e-12, 0);
  CHECK_NEAR(event_t(&x, 1), t1, 1e-6, 0);
  CHECK_NEAR(event_t(&x, 2), ts, 2e-6, 0);
  CHECK_NEAR(event_t(&x, 3), PI + t1, 1e-6, 0);
  CHECK_NEAR(val(&x, 0.5, 1), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 0.5, 2), 2.5 * sin(0.5), 1e-5, 0);
  CHECK_NEAR(val(&x, 3.5, 1), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 3.5, 2), 2.5 * sin(3.5), 1e-5, 0);
  CHECK(x.t && x.t->slides.n == 7);
  ev_free(&x);
}

/* Two sliding modes at once: x' = -sgn(x), y' = -sgn(y) from 1 and 2. x slides from t = 1; at
 * t = 2 y reaches its surface too and the run follows both (one augmented system with two
 * equivalent values): x = max(1 - t, 0), y = max(2 - t, 0), exact for every order (1e-9 on the
 * lines, the surfaces held to 1e-6), two sliding phases recorded, neither ending. */
static void test_sliding_mode_two(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = -sgn(x);\n"
                      "BI2 y = -sgn(y);\n"
                      "*TR; TR 0 3; IC x = 1, y = 2;\n"
                      "PRINT(30) x, y;\n");
  CHECK(rc == 0);
  CHECK(x.t && !x.t->failed);
  CHECK_NEAR(val(&x, 0.5, 1), 0.5, 1e-9, 0);
  CHECK_NEAR(val(&x, 1.5, 1), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 1.5, 2), 0.5, 1e-9, 0);
  CHECK_NEAR(val(&x, 2.5, 1), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 2.5, 2), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 3.0, 2), 0, 1e-6, 0);
  CHECK(nwarnings_with(&x, "sliding mode from time 1:") == 1);
  CHECK(nwarnings_with(&x, "sliding mode from time 2:") == 1);
  CHECK(x.t && x.t->slides.n == 2);
  CHECK(x.t && x.t->slides.n == 2 && strcmp(x.t->slides.v[0].text, "sgn(x)") == 0 &&
        fabs(x.t->slides.v[0].from - 1) <= 1e-9 && isnan(x.t->slides.v[0].to));
  CHECK(x.t && x.t->slides.n == 2 && strcmp(x.t->slides.v[1].text, "sgn(y)") == 0 &&
        fabs(x.t->slides.v[1].from - 2) <= 1e-9 && isnan(x.t->slides.v[1].to));
  ev_free(&x);
}

/* One of two sliding modes ends while the other goes on: x' = -sgn(x) + 2 stp(t - 2) from 1 and
 * y' = -sgn(y) from 1.5. x slides from t = 1, y from t = 1.5; at t = 2 the force 2 on x exceeds
 * what its friction can hold (the equivalent value would be 2): x leaves its surface, x = t - 2,
 * while y stays at 0 (the set of two becomes the set of y alone). */
static void test_sliding_mode_one_of_two_leaves(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = -sgn(x) + 2*stp(time - 2);\n"
                      "BI2 y = -sgn(y);\n"
                      "*TR; TR 0 3; IC x = 1, y = 1.5;\n"
                      "PRINT(30) x, y;\n");
  CHECK(rc == 0);
  CHECK(x.t && !x.t->failed);
  CHECK_NEAR(val(&x, 0.5, 1), 0.5, 1e-9, 0);
  CHECK_NEAR(val(&x, 1.2, 2), 0.3, 1e-9, 0);
  CHECK_NEAR(val(&x, 1.8, 1), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 1.8, 2), 0, 1e-6, 0);
  CHECK_NEAR(val(&x, 2.5, 1), 0.5, 1e-6, 0);
  CHECK_NEAR(val(&x, 3.0, 1), 1.0, 1e-6, 0);
  CHECK_NEAR(val(&x, 3.0, 2), 0, 1e-6, 0);
  CHECK(x.t && x.t->slides.n == 2);
  CHECK(x.t && x.t->slides.n == 2 && strcmp(x.t->slides.v[0].text, "sgn(x)") == 0 &&
        fabs(x.t->slides.v[0].to - 2) <= 1e-9);
  CHECK(x.t && x.t->slides.n == 2 && strcmp(x.t->slides.v[1].text, "sgn(y)") == 0 && isnan(x.t->slides.v[1].to));
  ev_free(&x);
}

/* Three blocks in a chain of springs, each with its own ideal Coulomb friction, all at rest at
 * t = 0 while a force 3 sin(2t) starts pulling the last: all three stick at once (one run that
 * starts on three sliding surfaces together), then they break away, stop and stick again in
 * turn, often with two or three stuck at the same time. The first break-away is the last block's,
 * when the pull reaches its friction 1.8: t = asin(0.6)/2 (the equivalent value is the pull over
 * 1.8, 1e-8). No closed form after that: the same chain with the friction regularised by a /LIN/
 * slope k0 = 1e5 (the course's way) must agree to 1e-4 in every position and velocity on the
 * grid (the regularisation itself moves them by O(R0/k0) ~ 2e-5). The run visits 7 different
 * sets of stuck blocks; with room for only 2 of their systems (each rebuilt when asked for again)
 * it must give the very same numbers, bit for bit. */
static void test_sliding_chain_of_three(void) {
  static const char chain[] =
      "*SYSTEM;\n"
      "m = 1; k = 10; R0 = 1.5; k0 = 1e5;\n"
      "%s"
      "M1 > C A1 = m; M2 > C A2 = m; M3 > C A3 = m;\n"
      "F1 > J A1 = %s; F2 > J A2 = %s; F3 > J A3 = %s;\n"
      "K1 > L A1 = 1/k; K2 > L A2-A1 = 1/k; K3 > L A3-A2 = 1/k;\n"
      "PUSH > J A3 = -3*sin(2*time);\n"
      "I1 > @Int A1, x1; I2 > @Int A2, x2; I3 > @Int A3, x3;\n"
      "*TR; TR 0 20;\n"
      "PRINT(200) x1, x2, x3, A1, A2, A3;\n";
  char ideal[1024], reg[1024];
  snprintf(ideal, sizeof ideal, chain, "", "R0*sgn(A1)", "0.8*R0*sgn(A2)", "1.2*R0*sgn(A3)");
  snprintf(reg, sizeof reg, chain,
           "dryf1 /LIN/ B=k0, L=-R0/k0, U=R0/k0, SL=0, SU=0;\n"
           "dryf2 /LIN/ B=k0, L=-0.8*R0/k0, U=0.8*R0/k0, SL=0, SU=0;\n"
           "dryf3 /LIN/ B=k0, L=-1.2*R0/k0, U=1.2*R0/k0, SL=0, SU=0;\n",
           "dryf1(A1)", "dryf2(A2)", "dryf3(A3)");
  evrun x, y;
  int rc = ev_run(&x, ideal);
  int rc2 = ev_run(&y, reg);
  CHECK(rc == 0 && rc2 == 0);
  CHECK(x.t && !x.t->failed);
  CHECK(nwarnings_with(&x, "sliding mode from time 0:") == 3);
  CHECK(x.t && x.t->slides.n >= 20);
  CHECK(x.t && x.t->slides.n >= 3 && strcmp(x.t->slides.v[2].text, "sgn(A3)") == 0 &&
        fabs(x.t->slides.v[2].to - 0.5 * asin(0.6)) <= 1e-8);
  double worst = 0;
  int compared = 0;
  for (int g = 0; g <= 200; g++) {
    double tt = 0.1 * g;
    for (int c = 1; c <= 6; c++) {
      double d = fabs(val(&x, tt, c) - val(&y, tt, c));
      if (!(d <= worst)) worst = d;
    }
    compared++;
  }
  CHECK(compared == 201);
  CHECK(worst < 1e-4);
  if (x.t)
    printf("  chain of three: %d sliding phases, %d events, %ld steps, max |ideal - regularised| %.2g\n",
           x.t->slides.n, nevents(&x), x.t->stats.steps, worst);
  evrun z;
  slide_sets = 2;
  int rc3 = ev_run(&z, ideal);
  slide_sets = 0;
  CHECK(rc3 == 0);
  CHECK(nrows(&z) == nrows(&x) && nrows(&x) > 0);
  int same = nrows(&z) == nrows(&x) && x.t && z.t;
  for (int r = 0; same && r < nrows(&x); r++)
    for (int c = 0; c <= 6; c++) same &= memcmp(&(double){cell(&x, r, c)}, &(double){cell(&z, r, c)}, sizeof(double)) == 0;
  CHECK(same);
  CHECK(z.t && x.t && z.t->stats.steps == x.t->stats.steps && nevents(&z) == nevents(&x));
  ev_free(&x);
  ev_free(&y);
  ev_free(&z);
}

/* A block at rest from t = 0 under a force its friction holds (m = 2, R0 = 4, F = 3): no branch of
 * sgn(v) is consistent at t0 itself, so the run starts on the sliding surface: v = 0, x = 0, the
 * friction I.R = 3 throughout (1e-9), one sliding phase from 0 that never ends. Then the same
 * block at rest under no force, hit at t = 0.5 by a step 3 stp(t - 0.5) (a breakpoint, not a
 * state event): it sticks there, I.R = 0 before and 3 after. */
static void test_sliding_start_and_step(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "m = 2; R0 = 4;\n"
                      "MASS > C Bx = m;\n"
                      "R > J Bx = R0*sgn(Bx);\n"
                      "PUSH > J Bx = -3;\n"
                      "BI > @Int Bx, xB;\n"
                      "*TR; TR 0 2;\n"
                      "PRINT(20) xB, Bx, I.R;\n");
  CHECK(rc == 0);
  for (int g = 0; g <= 20; g++) {
    CHECK_NEAR(val(&x, 0.1 * g, 1), 0, 1e-9, 0);
    CHECK_NEAR(val(&x, 0.1 * g, 2), 0, 1e-9, 0);
    CHECK_NEAR(val(&x, 0.1 * g, 3), 3, 1e-9, 0);
  }
  CHECK(x.t && x.t->slides.n == 1 && x.t->slides.v[0].from == 0 && isnan(x.t->slides.v[0].to));
  CHECK(nwarnings_with(&x, "section 1: sliding mode from time 0:") == 1);
  ev_free(&x);
  rc = ev_run(&x, "*SYSTEM;\n"
                  "m = 2; R0 = 4;\n"
                  "MASS > C Bx = m;\n"
                  "R > J Bx = R0*sgn(Bx);\n"
                  "PUSH > J Bx = -3*stp(time - 0.5);\n"
                  "BI > @Int Bx, xB;\n"
                  "*TR; TR 0 2;\n"
                  "PRINT(20) xB, Bx, I.R;\n");
  CHECK(rc == 0);
  CHECK_NEAR(val(&x, 0.3, 3), 0, 1e-9, 0);
  CHECK_NEAR(val(&x, 1.0, 3), 3, 1e-9, 0);
  CHECK_NEAR(val(&x, 2.0, 2), 0, 1e-9, 0);
  CHECK_NEAR(val(&x, 2.0, 1), 0, 1e-9, 0);
  ev_free(&x);
  /* in one run of a SWEEP the messages name the value */
  sweep_name = "F0";
  sweep_value = 2.5;
  rc = ev_run(&x, "*SYSTEM;\n"
                  "m = 2; R0 = 4;\n"
                  "MASS > C Bx = m;\n"
                  "R > J Bx = R0*sgn(Bx);\n"
                  "PUSH > J Bx = -3;\n"
                  "*TR; TR 0 1;\n"
                  "PRINT(10) Bx;\n");
  sweep_name = NULL;
  CHECK(rc == 0);
  CHECK(nwarnings_with(&x, "section 1 (F0 = 2.5): sliding mode from time 0:") == 1);
  ev_free(&x);
}

/* Two blocks stacked: A on the ground (friction 3 sgn(A)), B on A (friction 2 sgn(B - A)), pushed
 * by 2.5 and 1.5 N towards negative velocities, launched at A = 0.2, B = 1 m/s. Closed form:
 * both decelerate at 3.5 m/s^2 until A stops at t1 = 0.2/3.5 and sticks (its load 0.5 N < 3); B
 * goes on and meets A's velocity 0 at t2 = 1/3.5. Then the pair is pushed by 4 N, more than the
 * ground's 3: A's sliding mode must end at once although it was B's that just began (its
 * equivalent value would be 4/3), and the pair slides on together (B's contact holds: 1 N < 2)
 * at -0.5 m/s^2: A = B = -0.5 (t - t2), I.FG = -3. Velocities are piecewise linear (1e-7),
 * positions xA(1) = 0.2 t1 - 1.75 t1^2 - 0.25 (1 - t2)^2, xB(1) = t2 - 1.75 t2^2 - 0.25 (1 -
 * t2)^2 (1e-6). */
static void test_sliding_stacked_blocks(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "MASSA > C A = 1; MASSB > C B = 1;\n"
                      "FG > J A = 3*sgn(A);\n"
                      "FAB > J B-A = 2*sgn(B-A);\n"
                      "PA > J A = 2.5; PB > J B = 1.5;\n"
                      "IA > @Int A, xA; IB > @Int B, xB;\n"
                      "*TR; TR 0 1; IC A = 0.2, B = 1;\n"
                      "PRINT(100) xA, xB, A, B, I.FG, I.FAB;\n");
  const double t1 = 0.2 / 3.5, t2 = 1 / 3.5;
  CHECK(rc == 0);
  CHECK_NEAR(val(&x, 0.2, 3), 0, 1e-7, 0);
  CHECK_NEAR(val(&x, 0.2, 4), 1 - 3.5 * 0.2, 1e-7, 0);
  CHECK_NEAR(val(&x, 0.5, 3), -0.5 * (0.5 - t2), 1e-7, 0);
  CHECK_NEAR(val(&x, 0.5, 4), -0.5 * (0.5 - t2), 1e-7, 0);
  CHECK_NEAR(val(&x, 1.0, 3), -0.5 * (1 - t2), 1e-7, 0);
  CHECK_NEAR(val(&x, 1.0, 5), -3, 1e-6, 0);
  CHECK_NEAR(val(&x, 1.0, 1), 0.2 * t1 - 1.75 * t1 * t1 - 0.25 * (1 - t2) * (1 - t2), 1e-6, 0);
  CHECK_NEAR(val(&x, 1.0, 2), t2 - 1.75 * t2 * t2 - 0.25 * (1 - t2) * (1 - t2), 1e-6, 0);
  CHECK(x.t && x.t->slides.n == 2);
  CHECK(x.t && x.t->slides.n == 2 && strcmp(x.t->slides.v[0].text, "sgn(A)") == 0 &&
        fabs(x.t->slides.v[0].from - t1) <= 1e-9 && fabs(x.t->slides.v[0].to - t2) <= 1e-9);
  CHECK(x.t && x.t->slides.n == 2 && fabs(x.t->slides.v[1].from - t2) <= 1e-9 && isnan(x.t->slides.v[1].to));
  /* the note says what the end of A's mode asked: an equivalent value of -4/3 */
  CHECK(ndiags_with(&x, DIAG_NOTE, "'sgn(A)' ends at time") == 1);
  CHECK(ndiags_with(&x, DIAG_NOTE, "would be -1.33333, beyond [-1, 1]") == 1);
  ev_free(&x);
}

/* A sliding mode in which the states move: y' = 2 sgn(r - y) - y tracks r = 0.5 sin(0.7 t) once
 * it reaches it (|r' + r| < 2: the relay can hold y = r). From y = 1: y = -2 + 3 e^-t down to the
 * crossing tc (bisected here), then y = r exactly. Here sigma is an index-2 unknown whose error
 * estimate blows up as the step shrinks; the run must go on with it out of the error test: y
 * within 1e-6 of r on every grid point after tc, the entry at tc to 1e-6. */
static void test_sliding_tracking_relay(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "r = 0.5*sin(0.7*time); e = r - y;\n"
                      "BI1 y = 2*sgn(e) - y;\n"
                      "*TR; TR 0 15; IC y = 1;\n"
                      "PRINT(150) y, r;\n");
  double lo = 0, hi = 2;
  for (int k = 0; k < 200; k++) {
    double mid = 0.5 * (lo + hi);
    if (-2 + 3 * exp(-mid) > 0.5 * sin(0.7 * mid)) lo = mid;
    else hi = mid;
  }
  CHECK(rc == 0);
  CHECK(x.t && x.t->slides.n == 1 && fabs(x.t->slides.v[0].from - lo) <= 1e-6);
  double worst = 0;
  for (int g = 0; g <= 150; g++) {
    double tt = 0.1 * g;
    if (tt < lo + 0.05) continue;
    double d = fabs(val(&x, tt, 1) - 0.5 * sin(0.7 * tt));
    if (!(d <= worst)) worst = d;
  }
  CHECK(worst < 1e-6);
  CHECK_NEAR(val(&x, 0.2, 1), -2 + 3 * exp(-0.2), 1e-6, 0);
  ev_free(&x);
}

/* A sliding mode on an expression whose branches cannot be combined (floor) still stops the
 * run with the message naming it: x' = 1 - 2 floor(x + 1/2) from 1 falls to x = 1/2 at t = 1/2,
 * where floor(x + 1/2) = 0 pushes it back up. */
static void test_sliding_mode_unsupported(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = 1 - 2*floor(x + 0.5);\n"
                      "*TR; TR 0 1; IC x = 1;\n"
                      "PRINT(10) x;\n");
  CHECK(rc != 0);
  CHECK(x.t && x.t->message && strstr(x.t->message, "sliding mode") && strstr(x.t->message, "floor"));
  CHECK_NEAR(val(&x, 0.3, 1), 0.7, 1e-9, 0);
  ev_free(&x);
}

/* The chattering guard and the crawl guard: x' = 0.5 - floor(x) from x = 0.5 reaches x = 1 at
 * t = 1 (x = 0.5 + 0.5 t, exact for every order). There the right branch is consistent for an
 * instant (floor(1) = 1, x' = -0.5) but turns the solution straight back, and below 1 the left
 * branch pushes it up again: a sliding mode on a floor, which mpsim does not follow. The guard
 * must see the events pile up although the right limit of each equals its left (the warning,
 * naming floor(x)), and the run must then stop near t = 1 with a message naming floor(x) instead
 * of crawling on (before the guard: 10 million events of 2e-12 s each, 6 s, up to maxsteps) —
 * after at most a few 10,000 steps and well under a second, with the rows up to t = 1 kept. */
static void test_crawl_guard(void) {
  evrun x;
  int rc = ev_run(&x, "*SYSTEM;\n"
                      "BI1 x = 0.5 - floor(x);\n"
                      "*TR; TR 0 2; IC x = 0.5;\n"
                      "PRINT(4) x;\n");
  CHECK(rc != 0);
  CHECK(x.t && x.t->failed);
  CHECK(x.t && x.t->message && strstr(x.t->message, "'floor(x)'") && strstr(x.t->message, "steps advanced it"));
  CHECK(nwarnings_with(&x, "'floor(x)' changed more than 10 times") == 1);
  CHECK(x.t && x.t->stats.steps < 30000);
  CHECK(x.wall < 1.0);
  CHECK_NEAR(val(&x, 0.5, 1), 0.75, 1e-9, 0);
  CHECK_NEAR(val(&x, 1.0, 1), 1.0, 1e-9, 0);
  CHECK(x.t && !(cell(&x, nrows(&x) - 1, 0) > 1.001)); /* nothing printed past the stop */
  if (x.t) printf("  crawl guard: %ld steps, %d events, %.3g s\n", x.t->stats.steps, nevents(&x), x.wall);
  ev_free(&x);
}

/* ---- the event cases of tests/cases ---------------------------------------------------------------- */

/* The event times of the ev_* cases (their .expect.md derive them), which their .check files cannot
 * test: the number of events exactly, each time to the tolerance given (absolute, in s). A time
 * computed from a solution that every BDF order integrates exactly (a free parabola, a line) gets
 * 1e-9 relative; a time after a phase integrated at the default rtol 1e-6 gets the tolerance of
 * the case's checks of the crossing variable divided by its speed there. */
static void case_events(const char *name, int n, const double *te, const double *tol) {
  char path[200];
  snprintf(path, sizeof path, "tests/cases/%s.dyn", name);
  evrun x;
  int rc = ev_run_src(&x, NULL, path);
  CHECK(rc == 0);
  CHECK(nevents(&x) == n);
  for (int k = 0; k < n; k++) CHECK_NEAR(event_t(&x, k), te[k], tol[k], 0);
  if (x.t)
    printf("  %s: rc %d, %d events, %ld steps (%ld rejected), %.3g s\n", name, rc, nevents(&x), x.t->stats.steps,
           x.t->stats.rejected, x.wall);
  ev_free(&x);
}

static void test_case_event_times(void) {
  const double PI = 3.14159265358979323846;
  /* ev_drop_on_spring: contact at t1 = sqrt(2 h0/g) = 0.2 (free fall: 1e-9 relative), contact
   * duration tc = 2 (pi - atan(v0 w/g))/w (the contact is integrated: 1e-6 s, 3e-5 of tc), the
   * second contact one flight 2 v0/g later (the flight inherits the rebound error: the .check
   * allows 1e-4 m at 2 m/s, i.e. 5e-5 s) */
  {
    double g = 10, h0 = 0.2, w = 100, t1 = sqrt(2 * h0 / g), v0 = g * t1, tc = 2 * (PI - atan(v0 * w / g)) / w;
    double P = 2 * v0 / g + tc;
    double te[4] = {t1, t1 + tc, t1 + P, t1 + P + tc}, tol[4] = {1e-9 * t1, 1e-6, 5e-5, 5e-5};
    case_events("ev_drop_on_spring", 4, te, tol);
  }
  /* ev_coulomb_stop: the corner of the friction characteristic at (v0 - R0/k0)/(mu g) = 0.9999 s, the
   * ideal stop v0/(mu g) = 1 s less m/k0 (the velocity is linear in t before it: 1e-9 relative) */
  {
    double te[1] = {0.9999}, tol[1] = {1e-9 * 0.9999};
    case_events("ev_coulomb_stop", 1, te, tol);
  }
  /* ev_relay_oscillator: crossings at sqrt(2A) (2k + 1) = 2, 6, 10, 14 s; the first after a free
   * parabola (1e-9 relative), the others after restarts (the .check allows 1e-4 m at 2 m/s) */
  {
    double te[4] = {2, 6, 10, 14}, tol[4] = {2e-9, 5e-5, 5e-5, 5e-5};
    case_events("ev_relay_oscillator", 4, te, tol);
  }
  /* ev_coupling_masses: the impact at (sqrt 7 - 1)/3 s (a parabola from t0: the .check allows 1e-6 m
   * at 2.6 m/s; 1e-6 relative) */
  {
    double te[1] = {(sqrt(7.0) - 1) / 3}, tol[1] = {1e-6 * 0.5486};
    case_events("ev_coupling_masses", 1, te, tol);
  }
  /* ev_coulomb_breakaway: the sliding mode on v = 0 begins at the stop m v0/R0 = 1.5 s (v linear
   * before it: 1e-9 relative), the ramp starts at the breakpoint t1 = 2 (exact: 1e-12), the block
   * breaks away at t1 + R0/c = 4 s, where the equivalent value c (t - t1)/R0, linear in t, reaches
   * 1 (1e-9 relative) */
  {
    double te[3] = {1.5, 2, 4}, tol[3] = {1.5e-9, 1e-12, 4e-9};
    case_events("ev_coulomb_breakaway", 3, te, tol);
  }
  /* ev_stick_slip: the block reaches the belt speed at pi/12 s (after a sine arc integrated at rtol
   * 1e-6: 1e-7 s, the .check allows 1e-6 m/s at 1 m/s^2) and slips again at
   * pi/12 + (R0/k) cos(pi/6)/vb (the stick is linear; it inherits the error of pi/12: 1e-7 s) */
  {
    double t1 = PI / 12, te[2] = {t1, t1 + 0.5 * cos(PI / 6) / 0.5}, tol[2] = {1e-7, 1e-7};
    case_events("ev_stick_slip", 2, te, tol);
  }
  /* ev_two_blocks_friction: B's sliding mode begins at its stop mB vB0/RB = 1 s, A's at
   * mA vA0/RA = 1.5 s (v linear before: 1e-9 relative), the ramp's breakpoint at t1 = 2 (1e-12),
   * A's break-away at t1 + RA/c = 4 s (its equivalent value linear in t: 1e-9 relative) */
  {
    double te[4] = {1, 1.5, 2, 4}, tol[4] = {1e-9, 1.5e-9, 1e-12, 4e-9};
    case_events("ev_two_blocks_friction", 4, te, tol);
  }
}

int main(void) {
  test_crossing_in_step();
  test_two_crossings_in_one_step();
  test_tangent_touch();
  test_event_at_grid_point();
  test_event_at_t0();
  test_reinit_impulse_free();
  test_reinit_impulsive();
  test_reinit_impulsive_with_force();
  test_sliding_mode_followed();
  test_sliding_mode_comparisons();
  test_sliding_mode_leaves();
  test_sliding_mode_repeats();
  test_sliding_mode_two();
  test_sliding_mode_one_of_two_leaves();
  test_sliding_chain_of_three();
  test_sliding_start_and_step();
  test_sliding_stacked_blocks();
  test_sliding_tracking_relay();
  test_sliding_mode_unsupported();
  test_crawl_guard();
  test_case_event_times();
  return test_summary("test_events");
}
