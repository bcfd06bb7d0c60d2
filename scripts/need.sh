# Sourced by the set-up scripts: need COMMAND PACKAGE WHO installs the Debian package with apt-get when
# the command is missing and we are root, else says what to install and fails.
need() {
  command -v "$1" >/dev/null 2>&1 && return 0
  if [ "$(id -u)" = "0" ]; then
    echo "$3: $1 missing; installing it with apt-get"
    apt-get install -y "$2" >/dev/null 2>&1 || { apt-get update >/dev/null && apt-get install -y "$2" >/dev/null; }
  else
    echo "$3: $1 is missing; install it with: sudo apt-get install $2" >&2
    exit 1
  fi
}
