#!/usr/bin/env bash
# Installs what navcal needs on Debian 12, from Debian packages and the npm registry.
# Idempotent: packages already present are skipped; run as root (or through sudo).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
with_browser=0
[ "${1:-}" = "--with-browser" ] && with_browser=1

pkgs=(build-essential cmake ninja-build pkg-config git
      libeigen3-dev libgeographiclib-dev libboost1.74-dev nlohmann-json3-dev
      libsqlite3-dev sqlite3 libmodbus-dev libspdlog-dev libfmt-dev
      libcairo2-dev libpango1.0-dev fonts-noto-cjk libsodium-dev
      libgtest-dev libgmock-dev libbenchmark-dev nodejs npm curl)
[ "$with_browser" = 1 ] && pkgs+=(chromium)

missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
# A machine that already has node (e.g. from elsewhere) need not take Debian's.
if command -v node >/dev/null 2>&1 && command -v npm >/dev/null 2>&1; then
  tmp=(); for p in "${missing[@]}"; do [ "$p" = nodejs ] || [ "$p" = npm ] || tmp+=("$p"); done
  missing=("${tmp[@]}")
fi
if [ ${#missing[@]} -gt 0 ]; then
  echo "navcal: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# npm packages (lock files pin versions): the web UI, and the browser tests.
npm_dirs=(web)
[ "$with_browser" = 1 ] && npm_dirs+=(tests/e2e)
for d in "${npm_dirs[@]}"; do
  [ -f "$here/$d/package-lock.json" ] || continue
  if [ ! -d "$here/$d/node_modules" ] || [ "$here/$d/package-lock.json" -nt "$here/$d/node_modules/.package-lock.json" ]; then
    echo "navcal: installing npm packages in $d"
    (cd "$here/$d" && npm ci --no-audit --no-fund --loglevel=error)
  fi
done
