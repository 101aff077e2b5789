#!/bin/sh
# demo.sh — set up, build and try mpsim on a fresh Debian or Ubuntu machine.
#
#   ./demo.sh               install what the build needs (if missing), build, check an example
#   ./demo.sh --deps-only   only install what the build and `make test` need
#
# Packages are installed with apt-get, as root or through sudo, only when a tool is missing.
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

if [ -n "$missing" ]; then
  if [ "$(id -u)" -eq 0 ]; then
    SUDO=
  elif command -v sudo >/dev/null 2>&1; then
    SUDO=sudo
  else
    echo "demo.sh: the C compiler or make is missing; install '$missing' as root and run again" >&2
    exit 3
  fi
  echo "==> installing $missing"
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get update
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends $missing
else
  echo "==> build tools present (cc, make, ar)"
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
