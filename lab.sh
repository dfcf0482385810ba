#!/usr/bin/env bash
# One command for everything: sets up .venv on first use, then runs what you ask.
#   ./lab.sh serve [--port 8080 ...]   set up and launch the lab (http://127.0.0.1:8080)
#   ./lab.sh test  [pytest args ...]   set up (Python packages and Debian's chromium) and run all tests
#   ./lab.sh run EXPERIMENT --out DIR  headless experiments; ./lab.sh bench  benchmarks
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}

setup_python() {
    # $1: "dev" for the tests' extra packages, empty for what serving and running need.
    local extra=$1 stamp=".venv/.installed-${1:-base}" target="."
    [ -n "$extra" ] && target=".[$extra]"
    if [ ! -x .venv/bin/python ]; then
        "$PY" -m venv .venv
    fi
    # Reinstall when pyproject.toml changed since the last install.
    if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
        .venv/bin/python -m pip install -q --upgrade pip
        .venv/bin/python -m pip install -q -e "$target"
        touch "$stamp"
    fi
}

setup_browser() {
    # Real-browser tests drive Debian's chromium; it comes from apt, never from a download.
    if [ ! -x /usr/bin/chromium ]; then
        if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends chromium
    fi
}

cmd=${1:-serve}
shift || true
case "$cmd" in
    serve) setup_python ""; exec .venv/bin/trisphere serve "$@" ;;
    test) setup_python dev; setup_browser; exec .venv/bin/python -m pytest "$@" ;;
    run | bench) setup_python ""; exec .venv/bin/trisphere "$cmd" "$@" ;;
    *) echo "usage: ./lab.sh {serve|test|run|bench} [args...]" >&2; exit 2 ;;
esac
