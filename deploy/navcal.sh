#!/usr/bin/env bash
# The two quick-start commands (run as root on Debian 12, or through sudo):
#   deploy/navcal.sh serve [navcal serve options]   install, build, start the service
#   deploy/navcal.sh test                           install, build, run every test
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"

build_web() {
  echo "navcal: building the web UI"
  npm --prefix web run build --silent
}

case "${1:-}" in
  serve)
    shift
    bash deploy/install-deps.sh
    cmake --preset release >/dev/null
    cmake --build --preset release
    build_web
    exec build/release/app/navcal serve --web-root "$here/web/dist" "$@"
    ;;
  test)
    shift
    bash deploy/install-deps.sh --with-browser
    cmake --preset ci
    cmake --build --preset ci
    build_web
    npm --prefix web run check --silent
    ctest --preset ci "$@"
    ;;
  *)
    echo "usage: deploy/navcal.sh serve [--listen HOST:PORT] [--data-dir DIR] [--virtual-speed N] …" >&2
    echo "       deploy/navcal.sh test [ctest options, e.g. -L unit]" >&2
    exit 2
    ;;
esac
