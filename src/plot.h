/* plot.h — `--plot`: the result tables drawn through gnuplot (analyses.md 4), and the progress
 * line of long transients on a terminal.
 *
 * A plot is three files side by side: the picture, FILE.dat (the numbers, one block per run of a
 * sweep) and FILE.gp (the gnuplot script), so a user can edit the script and rerun it with
 * `gnuplot FILE.gp` in that folder. gnuplot runs as a child process (posix_spawn, no shell):
 * `gnuplot -d -c FILE.gp DATA OUTPUT`.
 *
 * SPEC is a comma-separated list of words (a comma inside parentheses belongs to the word):
 *   FILE.svg | FILE.png | FILE.pdf   the picture to write (default: STEM.svg, in -o DIR if given)
 *   -                                draw in the terminal (gnuplot's dumb terminal, on stdout)
 *   x:y                              one item against another (trajectory, phase plane)
 *   item                             plot only the items named (grouped by unit as usual)
 *   a+b                              items drawn in one panel whatever their units
 *   points                           markers at the computed points
 * Items are the printed columns, compared without regard to case and white space.
 *
 * What each table becomes: "tr" and "tra" the items against time; "dc" with more than one row
 * the items against its first column (the swept parameter); a section with SWEEP gives one curve
 * per swept value; "ac" and "fre" a Bode diagram (dB and phase against log frequency); a "pz"
 * table, or a DIR/STEM.N.pz.txt file written by this run, the pole-zero map. A plain DC result
 * (one row) and FOURIER tables are not drawn. One panel per unit, the unit on the axis; items
 * without a unit get a panel each. When several tables are drawn, FILE.svg becomes
 * FILE.N.KIND.svg for each (N the section).
 */
#ifndef MPSIM_PLOT_H
#define MPSIM_PLOT_H

#include <stdio.h>

#include "diag.h"
#include "results.h"

/* The message when gnuplot is not on PATH. */
#define PLOT_GNUPLOT_MISSING "gnuplot is needed for --plot; install it with: sudo apt-get install gnuplot-nox"

/* Draws the tables of r as SPEC says. outdir is -o DIR or NULL (the default picture goes there,
 * and pole-zero maps are read from there). Unless quiet, a note names every file written.
 * Returns 0, or 3 (a bad SPEC, nothing to plot, a file not writable, gnuplot missing or failing;
 * the reason is in d). The data and script files are written even when gnuplot is missing. */
int plot_results(const mp_results *r, const char *spec, const char *outdir, int quiet, mp_diags *d);

/* ---- the progress line ------------------------------------------------------------------------ */

/* Caller-owned state of one progress line on standard error:
 *
 *   progress *p = progress_new(!quiet);         // NULL-safe everywhere; off unless stderr is a tty
 *   ... in the step loop: progress_update(p, t, t0, tf, steps, events);
 *   progress_done(p);                           // erases the line (p can be reused)
 *   progress_free(p);
 *
 * Nothing is shown during the first 0.5 s, then the line is redrawn at most 10 times a second:
 *   "  t = 1.25 s   41.7%   1234 steps   3 events". An update costs one clock read. */
typedef struct progress progress;

progress *progress_new(int enabled);
/* The same on stream f whatever it is, with the given start delay and redraw interval in
 * seconds (for tests). */
progress *progress_new_stream(FILE *f, double delay, double interval);
void progress_update(progress *p, double t, double t0, double tf, long steps, long events);
void progress_done(progress *p);
void progress_free(progress *p);

#endif
