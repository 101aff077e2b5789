#!/bin/sh
# run_tests.sh — every fast test of mpsim, one counted result per test.
#
#   BUILD=build sh tests/run_tests.sh      (what `make test` runs; `make asan` uses BUILD=build-asan)
#   VERBOSE=1 ...                          also print a line for every test that passes
#
# Runs, in this order:
#   unit    every binary $BUILD/tests/test_* (passes when it exits 0; its summary line is shown)
#   cases   every tests/cases/*.dyn through `mpsim check` (exit 0 and some output)
#   bad     every tests/bad/*.dyn through `mpsim check`; line 1 of each file states the expectation:
#             : expect exit=STATUS line=N [msg="substring"]
#           the exit status must be STATUS, the first `error:` line on stderr must name FILE:N:
#           (the path or the basename), and its message (or a note after it) must contain the
#           substring, compared without regard to case
#   fuzz    $BUILD/fuzz_replay (when built) on every file of tests/fuzz/corpus and tests/fuzz/crashes
#   cli     the command line: --version, --help, usage and I/O errors, -D, params
#   plot    --plot: every kind of plot, the formats, the terminal, the example headers' commands,
#           bad SPECs, gnuplot missing (needs gnuplot and python3; skipped with a note without)
# Every command runs under `timeout 20`. The last line is `N passed, N failed`; the exit status is
# 0 only when nothing failed.

cd "$(dirname "$0")/.." || exit 3
BUILD=${BUILD:-build}
MPSIM=$BUILD/mpsim
LIMIT=20
VERBOSE=${VERBOSE:-0}
unset MPSIM_PATH

tmp=$(mktemp -d "${TMPDIR:-/tmp}/mpsim-tests.XXXXXX") || exit 3
trap 'rm -rf "$tmp"' EXIT
trap 'exit 130' INT TERM
OUT=$tmp/out
ERR=$tmp/err

passed=0
failed=0

pass() {
  passed=$((passed + 1))
  if [ "$VERBOSE" = 1 ]; then printf 'ok   %s\n' "$1"; fi
}

fail() {
  failed=$((failed + 1))
  printf 'FAIL %s: %s\n' "$1" "$2"
}

# run CMD ARGS...: stdout to $OUT, stderr to $ERR, exit status in $rc.
run() {
  timeout "$LIMIT" "$@" >"$OUT" 2>"$ERR" </dev/null
  rc=$?
}

# Why a command did not give the status wanted, in a few words.
status_text() {
  case $rc in
    124) echo "timed out after ${LIMIT}s" ;;
    126 | 127) echo "could not run (exit $rc)" ;;
    *)
      if [ "$rc" -gt 128 ]; then
        echo "killed by signal $((rc - 128))"
      else
        echo "exit $rc"
      fi
      ;;
  esac
}

# The first line of a file, shortened, for failure messages.
first_line() {
  sed -n '1{s/^\(.\{0,160\}\).*/\1/;p;}' "$1"
}

lower() {
  tr '[:upper:]' '[:lower:]'
}

# ---- unit tests ------------------------------------------------------------------------------------

for t in "$BUILD"/tests/test_*; do
  [ -f "$t" ] && [ -x "$t" ] || continue
  name=unit/$(basename "$t")
  run "$t"
  summary=$(grep 'passed, .* failed' "$OUT" | tail -n 1)
  [ -n "$summary" ] && printf '  unit: %s\n' "$summary"
  if [ "$rc" -eq 0 ]; then
    pass "$name"
  else
    fail "$name" "$(status_text)$(sed -n '1{s/^/; /;p;}' "$ERR")"
    sed -n '2,10{s/^/    /;p;}' "$ERR"
  fi
done

# ---- the course cases: must check cleanly ---------------------------------------------------------

for f in tests/cases/*.dyn; do
  [ -f "$f" ] || continue
  name="check $f"
  run "$MPSIM" check "$f"
  if [ "$rc" -ne 0 ]; then
    fail "$name" "$(status_text), expected 0; $(first_line "$ERR")"
  elif [ ! -s "$OUT" ]; then
    fail "$name" "no summary printed on stdout"
  else
    pass "$name"
  fi
done

# ---- the course cases: numbers against their .check files ----------------------------------------

grep -v '^#' tests/cases/numeric.list | while read -r c kinds; do
  [ -n "$c" ] || continue
  run python3 tests/tools/check_case.py "tests/cases/$c.dyn" --mpsim "$MPSIM" --kinds "$kinds" --timeout 60
  summary=$(tail -n 1 "$OUT")
  if [ "$rc" -eq 0 ]; then
    echo "pass numbers $c ($summary)" >>"$tmp/numbers"
  else
    echo "FAIL numbers $c: $summary; $(grep -m 3 -E '^(FAIL|#)' "$OUT" | tr '\n' ' ')" >>"$tmp/numbers"
  fi
done
if [ -f "$tmp/numbers" ]; then
  while IFS= read -r line; do
    case $line in
      pass*) pass "${line#pass }"; printf '  %s\n' "${line#pass }" ;;
      *) fail "${line#FAIL }" "checks failed" ;;
    esac
  done <"$tmp/numbers"
fi

# ---- the bad-input corpus: status, line and message of the first error ----------------------------

for f in tests/bad/*.dyn; do
  [ -f "$f" ] || continue
  name="bad $f"
  hdr=$(sed -n 1p "$f")
  case $hdr in
    ': expect '*) ;;
    *)
      fail "$name" "line 1 is not ': expect exit=N line=N [msg=\"...\"]'"
      continue
      ;;
  esac
  want_exit=$(printf '%s\n' "$hdr" | sed -n 's/.*[ ]exit=\([0-9][0-9]*\).*/\1/p')
  want_line=$(printf '%s\n' "$hdr" | sed -n 's/.*[ ]line=\([0-9][0-9]*\).*/\1/p')
  want_msg=$(printf '%s\n' "$hdr" | sed -n 's/.*[ ]msg="\([^"]*\)".*/\1/p')
  if [ -z "$want_exit" ]; then
    fail "$name" "no exit=N in line 1"
    continue
  fi
  run "$MPSIM" check "$f"
  if [ "$rc" -ne "$want_exit" ]; then
    fail "$name" "$(status_text), expected exit $want_exit; $(first_line "$ERR")"
    continue
  fi
  if [ -n "$want_line" ]; then
    first=$(grep -m 1 'error:' "$ERR")
    if [ -z "$first" ]; then
      fail "$name" "no 'error:' line on stderr"
      continue
    fi
    base=$(basename "$f")
    case $first in
      "$f:$want_line:"* | "./$f:$want_line:"* | "$base:$want_line:"* | */"$base:$want_line:"*) ;;
      *)
        fail "$name" "first error should name line $want_line: $first"
        continue
        ;;
    esac
    if [ -n "$want_msg" ]; then
      # the message of the first error (without its location) and any notes that follow it
      text=$(awk '
        seen && /error:/ { exit }
        seen && /(note|hint|help):/ { sub(/^.*(note|hint|help):/, ""); print }
        !seen && /error:/ { seen = 1; sub(/^[^ ]*[ ]*error:/, ""); print }' "$ERR" | lower)
      m=$(printf '%s' "$want_msg" | lower)
      case $text in
        *"$m"*) ;;
        *)
          fail "$name" "first error should mention \"$want_msg\": $first"
          continue
          ;;
      esac
    fi
  fi
  pass "$name"
done

# ---- fuzz corpus replay ---------------------------------------------------------------------------

if [ -x "$BUILD/fuzz_replay" ]; then
  # one process per folder: thousands of inputs replay in seconds
  for dir in tests/fuzz/corpus tests/fuzz/crashes; do
    [ -d "$dir" ] || continue
    find "$dir" -type f | sort >"$tmp/fuzz.list"
    [ -s "$tmp/fuzz.list" ] || continue
    count=$(wc -l <"$tmp/fuzz.list")
    saved=$LIMIT
    LIMIT=300
    timeout "$LIMIT" xargs "$BUILD/fuzz_replay" <"$tmp/fuzz.list" >"$OUT" 2>"$ERR"
    rc=$?
    LIMIT=$saved
    if [ "$rc" -eq 0 ]; then
      pass "fuzz replay $dir ($count inputs)"
      printf '  fuzz: replayed %s inputs of %s\n' "$count" "$dir"
    else
      fail "fuzz replay $dir" "$(status_text); $(first_line "$ERR")"
    fi
  done
fi

# ---- the command line -----------------------------------------------------------------------------

EQ=tests/cases/m1_static_equilibrium.dyn

run "$MPSIM" --version
if [ "$rc" -eq 0 ] && [ -s "$OUT" ]; then pass "cli --version"; else fail "cli --version" "$(status_text), expected 0 and a version on stdout"; fi

run "$MPSIM" --help
if [ "$rc" -ne 0 ]; then
  fail "cli --help" "$(status_text), expected 0"
elif ! grep -q 'check' "$OUT"; then
  fail "cli --help" "the help text on stdout does not mention 'check'"
else
  pass "cli --help"
fi

run "$MPSIM"
if [ "$rc" -eq 3 ]; then pass "cli no arguments"; else fail "cli no arguments" "$(status_text), expected 3"; fi

run "$MPSIM" check
if [ "$rc" -eq 3 ]; then pass "cli check without a file"; else fail "cli check without a file" "$(status_text), expected 3"; fi

run "$MPSIM" check "$EQ" --no-such-option
if [ "$rc" -eq 3 ]; then pass "cli unknown option"; else fail "cli unknown option" "$(status_text), expected 3"; fi

run "$MPSIM" check /nonexistent.dyn
if [ "$rc" -eq 3 ]; then pass "cli missing file"; else fail "cli missing file" "$(status_text), expected 3"; fi

run "$MPSIM" check "$EQ" -D nosuch=1
if [ "$rc" -ne 3 ] && [ "$rc" -ne 1 ]; then
  fail "cli -D nosuch=1" "$(status_text), expected 3 or 1"
elif ! cat "$OUT" "$ERR" | grep -q 'nosuch'; then
  fail "cli -D nosuch=1" "no message names 'nosuch'"
else
  pass "cli -D nosuch=1"
fi

run "$MPSIM" params "$EQ"
if [ "$rc" -ne 0 ]; then
  fail "cli params" "$(status_text), expected 0; $(first_line "$ERR")"
elif ! grep -qw 'g' "$OUT"; then
  fail "cli params" "parameter g not listed"
elif ! grep -qF '9.81' "$OUT"; then
  fail "cli params" "value 9.81 not listed"
elif ! grep -qF '[m/s]' "$OUT"; then
  fail "cli params" "unit [m/s] not listed"
else
  pass "cli params"
fi

# the README's demo: the examples check and list their parameters
for f in examples/*.dyn; do
  [ -f "$f" ] || continue
  run "$MPSIM" check "$f"
  if [ "$rc" -eq 0 ] && [ -s "$OUT" ]; then pass "cli check $f"; else fail "cli check $f" "$(status_text), expected 0; $(first_line "$ERR")"; fi
done
if [ -f examples/quarter_car.dyn ]; then
  run "$MPSIM" params examples/quarter_car.dyn
  if [ "$rc" -ne 0 ]; then
    fail "cli params examples/quarter_car.dyn" "$(status_text), expected 0; $(first_line "$ERR")"
  elif ! grep -q 'kAB.*16000.*\[N/m\]' "$OUT"; then
    fail "cli params examples/quarter_car.dyn" "no line 'kAB 16000 [N/m] ...'"
  else
    pass "cli params examples/quarter_car.dyn"
  fi
fi

# ---- plots: --plot through gnuplot ---------------------------------------------------------------
# Each kind of plot gives a well-formed file with the expected number of curves (gnuplot's SVG puts
# each curve in a <g id="gnuplot_plot_N..."> group), PNG and PDF files have their headers, the
# terminal plot is drawn, every plot command in the headers of examples/*.dyn runs, and without
# gnuplot the status is 3 with the install command named and the data still written. Without
# python3 (the XML parser) or gnuplot, the tests that need them are skipped with a line saying so.

# svg_curves FILE: the number of curves of a gnuplot SVG, or -1 when it is not well-formed XML
svg_curves() {
  python3 -c '
import sys, xml.etree.ElementTree as ET
try:
    root = ET.parse(sys.argv[1]).getroot()
except Exception:
    print(-1)
    sys.exit(0)
if not root.tag.endswith("svg"):
    print(-1)
else:
    print(sum(1 for e in root.iter() if e.tag.endswith("}g") and e.get("id", "").startswith("gnuplot_plot_")))
' "$1" 2>/dev/null || echo -1
}

# png_size FILE: "WIDTH HEIGHT" from the IHDR chunk of a PNG, "not a PNG" otherwise
png_size() {
  python3 -c '
import struct, sys
d = open(sys.argv[1], "rb").read(32)
if d[:8] != b"\x89PNG\r\n\x1a\n" or d[12:16] != b"IHDR":
    print("not a PNG")
else:
    print("%d %d" % struct.unpack(">II", d[16:24]))
' "$1" 2>/dev/null || echo "not a PNG"
}

# plot_svg NAME CURVES ARGS...: mpsim ARGS must exit 0 and leave $tmp/plot/NAME.svg with CURVES curves
plot_svg() {
  pname=$1 want=$2
  shift 2
  run "$MPSIM" "$@"
  got=$(svg_curves "$tmp/plot/$pname.svg")
  if [ "$rc" -ne 0 ]; then
    fail "plot $pname" "$(status_text), expected 0; $(grep -m 1 error "$ERR")"
  elif [ ! -s "$tmp/plot/$pname.svg" ]; then
    fail "plot $pname" "no picture $pname.svg"
  elif [ "$got" != "$want" ]; then
    fail "plot $pname" "the SVG has $got curves (-1: not well-formed), expected $want"
  else
    pass "plot $pname"
  fi
}

mkdir -p "$tmp/plot"
P=$tmp/plot
have_python=0
command -v python3 >/dev/null 2>&1 && have_python=1
if ! command -v gnuplot >/dev/null 2>&1; then
  echo "  skip: gnuplot is not installed (sudo apt-get install gnuplot-nox): only the missing-gnuplot path is tested"
elif [ "$have_python" -eq 0 ]; then
  echo "  skip: python3 is not installed: the plot files are not checked"
else
  # the README's demo command: the quarter car with its results and plot in one folder
  run "$MPSIM" examples/quarter_car.dyn -o "$P/results" --plot "$P/results/quarter_car.svg"
  got=$(svg_curves "$P/results/quarter_car.svg")
  if [ "$rc" -ne 0 ]; then
    fail "plot: the README's demo" "$(status_text), expected 0; $(grep -m 1 error "$ERR")"
  elif [ "$got" != 5 ]; then
    fail "plot: the README's demo" "quarter_car.svg has $got curves (-1: not well-formed), expected 5"
  elif ! grep -qF "plot written to $P/results/quarter_car.svg" "$ERR"; then
    fail "plot: the README's demo" "the file name of the plot is not printed"
  elif [ ! -s "$P/results/quarter_car.gp" ] || [ ! -s "$P/results/quarter_car.dat" ] || [ ! -s "$P/results/quarter_car.1.tr.csv" ]; then
    fail "plot: the README's demo" "the script, the data or the CSV file is missing"
  else
    pass "plot: the README's demo"
  fi

  # items against time, against a swept parameter, one curve per swept value, a phase plane,
  # markers, a Bode diagram, a pole-zero map
  plot_svg spring 2 examples/spring_mass_step.dyn --plot "$P/spring.svg"
  plot_svg sweep 6 examples/damping_sweep.dyn --plot "$P/sweep.svg"
  plot_svg dcsweep 3 examples/m1_static_equilibrium.dyn --plot "$P/dcsweep.svg"
  plot_svg phase 1 examples/m4_dry_friction.dyn --plot "xB:Bx,$P/phase.svg"
  plot_svg phase3 3 examples/damping_sweep.dyn --plot "yA:Ay" --plot "$P/phase3.svg"
  plot_svg bode.2.ac 4 examples/m7_4_seismograph.dyn -o "$P/seis" --plot "$P/bode.svg"
  plot_svg lrc.3.pz 2 examples/m7_3_lrc_circuit.dyn -o "$P/lrc" --plot "$P/lrc.svg"
  plot_svg marks 1 examples/spring_mass_step.dyn --plot "points,yA,$P/marks.svg"
  rows=$("$MPSIM" examples/spring_mass_step.dyn -q | sed -n '3,$p' | wc -l)
  marks=$(grep -o "xlink:href='#gpPt" "$P/marks.svg" 2>/dev/null | wc -l)
  if [ "$marks" -ge "$rows" ] && [ "$rows" -gt 10 ]; then
    pass "plot markers at the computed points"
  else
    fail "plot markers at the computed points" "$marks markers for $rows rows"
  fi

  # PNG (header and size: 900 wide, the title and one panel) and PDF
  run "$MPSIM" examples/spring_mass_step.dyn --plot "yA,$P/one.png"
  size=$(png_size "$P/one.png")
  if [ "$rc" -eq 0 ] && [ "$size" = "900 464" ]; then pass "plot png"; else fail "plot png" "$(status_text), PNG size '$size', expected '900 464'"; fi
  run "$MPSIM" examples/spring_mass_step.dyn --plot "$P/one.pdf"
  if [ "$rc" -eq 0 ] && [ "$(head -c 5 "$P/one.pdf" 2>/dev/null)" = "%PDF-" ]; then pass "plot pdf"; else fail "plot pdf" "$(status_text), no PDF header"; fi

  # the terminal
  run env COLUMNS=100 "$MPSIM" examples/spring_mass_step.dyn --plot -
  if [ "$rc" -ne 0 ]; then
    fail "plot in the terminal" "$(status_text), expected 0; $(grep -m 1 error "$ERR")"
  elif ! grep -q 'pushed by a step force — 1. transient analysis' "$OUT" || ! grep -q 'time \[s\]' "$OUT" ||
    [ "$(grep -c -- '+------' "$OUT")" -lt 4 ]; then
    fail "plot in the terminal" "no title, axis label or frames in the output"
  else
    pass "plot in the terminal"
  fi

  # every plot command of the example headers runs (in a scratch folder: they write into .)
  mkdir -p "$P/ex"
  case $MPSIM in /*) ABS_MPSIM=$MPSIM ;; *) ABS_MPSIM=$PWD/$MPSIM ;; esac
  ln -s "$PWD/examples" "$P/ex/examples"
  grep -h '^:   mpsim examples/' examples/*.dyn | sed 's/^:   mpsim //' >"$P/ex/commands"
  n=0
  bad=
  while IFS= read -r args; do
    n=$((n + 1))
    set -f
    # shellcheck disable=SC2086
    (cd "$P/ex" && timeout "$LIMIT" "$ABS_MPSIM" $args -q </dev/null >"$OUT" 2>"$ERR")
    code=$?
    set +f
    [ "$code" -eq 0 ] || bad="$bad; 'mpsim $args' exit $code: $(grep -m 1 error "$ERR")"
  done <"$P/ex/commands"
  if [ "$n" -lt 30 ]; then
    fail "plot: the commands of the example headers" "only $n found"
  elif [ -n "$bad" ]; then
    fail "plot: the commands of the example headers" "${bad#; }"
  else
    pass "plot: the $n commands of the example headers"
  fi
fi

# bad SPECs fail before anything runs; an unknown item after
run "$MPSIM" examples/spring_mass_step.dyn --plot "$P/x.jpg"
if [ "$rc" -eq 3 ] && [ ! -s "$OUT" ] && grep -q '.svg, .png or .pdf' "$ERR"; then pass "plot bad format"; else fail "plot bad format" "$(status_text), expected 3, no output and the formats named"; fi
run "$MPSIM" examples/spring_mass_step.dyn --plot "nosuch,$P/x.svg"
if [ "$rc" -eq 3 ] && grep -q "no printed item 'nosuch' (the items are: time, yA, Ay)" "$ERR"; then pass "plot unknown item"; else fail "plot unknown item" "$(status_text), expected 3 and the items listed"; fi

# without gnuplot: exit 3, the install command, the data and the script written
run env PATH=/nonexistent "$MPSIM" examples/spring_mass_step.dyn --plot "$P/nognuplot.svg"
if [ "$rc" -ne 3 ]; then
  fail "plot without gnuplot" "$(status_text), expected 3"
elif ! grep -qF 'gnuplot is needed for --plot; install it with: sudo apt-get install gnuplot-nox' "$ERR"; then
  fail "plot without gnuplot" "no message with the install command"
elif [ ! -s "$P/nognuplot.dat" ] || [ ! -s "$P/nognuplot.gp" ] || [ -e "$P/nognuplot.svg" ]; then
  fail "plot without gnuplot" "the data and the script should be written, the picture not"
elif ! grep -q 'yA \[m\]' "$OUT"; then
  fail "plot without gnuplot" "the table was not printed"
else
  pass "plot without gnuplot"
fi

# the progress line of a run longer than half a second: on a terminal (a pseudo-terminal made by
# script(1)) it shows the time, percentage, steps and events and is erased at the end; nothing of
# it when standard error is not a terminal, or with --quiet
LONG="examples/quarter_car.dyn -D tf=20000"
cr=$(printf '\r')
# shellcheck disable=SC2086
run "$MPSIM" $LONG
if [ "$rc" -eq 0 ] && ! grep -q "$cr" "$ERR" && ! grep -q 'steps' "$ERR"; then pass "no progress line off a terminal"; else fail "no progress line off a terminal" "$(status_text); $(first_line "$ERR")"; fi
case $MPSIM in /*) ABS_MPSIM=$MPSIM ;; *) ABS_MPSIM=$PWD/$MPSIM ;; esac
if command -v script >/dev/null 2>&1; then
  for q in "" " --quiet"; do
    timeout 120 script -qec "$ABS_MPSIM $LONG$q >/dev/null" "$tmp/typescript" >/dev/null 2>&1 </dev/null
    rc=$?
    shown=$(tr '\r' '\n' <"$tmp/typescript" | grep -c '^  t = [0-9.e+]* s  *[0-9.]*%   [0-9]* steps   0 events')
    erased=$(tr -d '\n' <"$tmp/typescript" | grep -c "$cr  *$cr")
    if [ "$rc" -ne 0 ]; then
      fail "progress line on a terminal$q" "$(status_text)"
    elif [ -z "$q" ] && { [ "$shown" -lt 1 ] || [ "$erased" -lt 1 ]; }; then
      fail "progress line on a terminal" "no progress line shown and erased in: $(tr '\r' '|' <"$tmp/typescript" | head -c 300)"
    elif [ -n "$q" ] && [ "$shown" -ne 0 ]; then
      fail "progress line on a terminal$q" "a progress line despite --quiet"
    else
      pass "progress line on a terminal$q"
    fi
  done
else
  echo "  skip: script(1) is not installed: the progress line on a terminal is not tested"
fi

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
