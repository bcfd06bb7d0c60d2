#!/bin/sh
# Set-up of make bench: valgrind for the instruction-count check (tests/benchmarks/test_callgrind.py),
# installed with apt-get when missing and running as root, else say what to install.
set -eu
. "$(dirname "$0")/need.sh"
need valgrind valgrind bench
