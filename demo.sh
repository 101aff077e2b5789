#!/bin/sh
# demo.sh — set up, build and try mpsim on a fresh Debian or Ubuntu machine.
#
#   ./demo.sh               install what is missing, build, run an example and plot it
#   ./demo.sh --deps-only   only install what the build and `make test` need
#
# Packages are installed with apt-get, as root or through sudo, only when something is missing:
# the compiler and make (build-essential), KLU (libsuitesparse-dev), LAPACKE (liblapacke-dev,
# libopenblas-dev; liblapack3 libblas3; liblapack-dev libblas-dev gfortran to link the reference
# LAPACK in), gnuplot (gnuplot-nox) and python3 (the test suite's checker).
set -eu
cd "$(dirname "$0")"

deps_only=0
case "${1:-}" in
  --deps-only) deps_only=1 ;;
  "") ;;
  -h | --help)
    sed -n '2,7s/^# \{0,1\}//p' "$0"
    exit 0
    ;;
  *)
    echo "demo.sh: unknown option '$1' (use --deps-only or nothing)" >&2
    exit 3
    ;;
esac

missing=
for tool in cc make ar; do
  command -v "$tool" >/dev/null 2>&1 || missing=build-essential
done
[ -f /usr/include/suitesparse/klu.h ] || missing="$missing libsuitesparse-dev"
[ -f /usr/include/lapacke.h ] || missing="$missing liblapacke-dev libopenblas-dev"
[ -f /usr/lib/x86_64-linux-gnu/lapack/liblapack.so.3 ] || missing="$missing liblapack3 libblas3"
[ -f /usr/lib/x86_64-linux-gnu/lapack/liblapack.a ] || missing="$missing liblapack-dev libblas-dev"
case "$(cc -print-file-name=libgfortran.a 2>/dev/null)" in /*) ;; *) missing="$missing gfortran" ;; esac
command -v gnuplot >/dev/null 2>&1 || missing="$missing gnuplot-nox"
command -v python3 >/dev/null 2>&1 || missing="$missing python3"
missing=${missing# }

if [ -n "$missing" ]; then
  if [ "$(id -u)" -eq 0 ]; then
    SUDO=
  elif command -v sudo >/dev/null 2>&1; then
    SUDO=sudo
  else
    echo "demo.sh: packages are missing; install them as root and run again: apt-get install $missing" >&2
    exit 3
  fi
  echo "==> installing $missing"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $missing
else
  echo "==> build tools and libraries present (cc, make, KLU, LAPACKE, gnuplot, python3)"
fi

[ "$deps_only" -eq 1 ] && exit 0

echo "==> make"
make

echo
echo "==> ./build/mpsim check examples/quarter_car.dyn"
./build/mpsim check examples/quarter_car.dyn

echo
echo "==> ./build/mpsim params examples/quarter_car.dyn"
./build/mpsim params examples/quarter_car.dyn

# the demo command of the README: run the example, keep its results and draw them
echo
echo "==> ./build/mpsim examples/quarter_car.dyn -o results --plot results/quarter_car.svg"
./build/mpsim examples/quarter_car.dyn -o results --plot results/quarter_car.svg | tail -n 5
echo "    (last rows of the table; all of it is in results/quarter_car.1.tr.csv)"
if [ -s results/quarter_car.svg ]; then
  echo
  echo "==> the plot: results/quarter_car.svg (open it in a web browser)"
else
  echo "demo.sh: results/quarter_car.svg was not written" >&2
  exit 1
fi
