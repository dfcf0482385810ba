#!/usr/bin/env bash
# One command for everything: sets up .venv on first use, then runs what you ask.
#   ./lab.sh serve [--port 8080 ...]   set up and launch the lab (http://127.0.0.1:8080)
#   ./lab.sh test  [pytest args ...]   set up (Python packages, Debian's chromium and EGL) and run all tests
#   ./lab.sh test --latest [...]       the same with the newest versions the ranges allow (.venv-latest)
#   ./lab.sh lock                      refresh requirements.lock from pyproject.toml's ranges
#   ./lab.sh run EXPERIMENT --out DIR  headless experiments; ./lab.sh bench  benchmarks
#   ./lab.sh render RUN.parquet --out run.mp4   a video of a saved run (EGL from apt)
set -euo pipefail
cd "$(dirname "$0")"
PY=${PYTHON:-python3}

LOCK=requirements.lock  # every package and version the tests passed with; ./lab.sh lock refreshes it

setup_python() {
    # $1: the extra ("dev" for the tests' packages, empty for what serving and running need);
    # $2: the venv. .venv installs the versions of $LOCK; .venv-latest (./lab.sh test --latest)
    # the newest ones pyproject.toml's ranges allow.
    local extra=$1 venv=${2:-.venv} target="."
    local stamp="$venv/.installed-${1:-base}" pins=(-c "$LOCK")
    [ -n "$extra" ] && target=".[$extra]"
    [ "$venv" = .venv-latest ] && pins=(--upgrade --upgrade-strategy eager)
    if [ ! -x "$venv/bin/python" ]; then
        "$PY" -m venv "$venv"
    fi
    # Reinstall when pyproject.toml or the lock changed since the last install.
    if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ "$LOCK" -nt "$stamp" ]; then
        "$venv/bin/python" -m pip install -q --upgrade pip
        "$venv/bin/python" -m pip install -q "${pins[@]}" -e "$target"
        # numba compiles the control period's kernels (and the network's, which they call)
        # into __pycache__ once, about 12 s: here, so that the first launch does not wait.
        "$venv/bin/python" -c "import robot.kernels; robot.kernels.compiled()"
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

setup_render() {
    # `trisphere render` draws with MuJoCo's offscreen OpenGL through EGL and Mesa's software
    # renderer (no GPU or display needed); from apt like chromium.
    if ! dpkg -s libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 >/dev/null 2>&1; then
        if [ "$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi
        $SUDO apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends \
            libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0
    fi
}

cmd=${1:-serve}
shift || true
case "$cmd" in
    serve) setup_python ""; exec .venv/bin/trisphere serve "$@" ;;
    test)
        venv=.venv
        if [ "${1:-}" = --latest ]; then venv=.venv-latest; shift; fi
        setup_python dev "$venv"; setup_browser; setup_render
        exec "$venv/bin/python" -m pytest "$@" ;;
    run | bench) setup_python ""; exec .venv/bin/trisphere "$cmd" "$@" ;;
    render) setup_python render; setup_render; exec .venv/bin/trisphere render "$@" ;;
    lock)
        # Resolved for every platform and Python the project supports (uv's universal mode),
        # so one lock serves Linux, macOS and Windows alike.
        setup_python dev
        exec .venv/bin/uv pip compile pyproject.toml --all-extras --universal \
            --python-version 3.11 --upgrade --quiet -o "$LOCK" "$@" ;;
    *) echo "usage: ./lab.sh {serve|test [--latest]|run|bench|render|lock} [args...]" >&2; exit 2 ;;
esac
