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

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
