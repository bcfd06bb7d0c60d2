#!/bin/sh
# Set-up of make bench: valgrind for the instruction-count check (tests/benchmarks/test_callgrind.py),
# installed with apt-get when missing and running as root, else say what to install.
set -eu
if ! command -v valgrind >/dev/null 2>&1; then
  if [ "$(id -u)" = "0" ]; then
    echo "bench: valgrind missing; installing it with apt-get"
    apt-get install -y valgrind >/dev/null 2>&1 || { apt-get update >/dev/null && apt-get install -y valgrind >/dev/null; }
  else
    echo "bench: valgrind is missing; install it with: sudo apt-get install valgrind" >&2
    exit 1
  fi
fi
