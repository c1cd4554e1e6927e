#!/usr/bin/env bash
# Builds navcal's libFuzzer targets (fuzz/, `cmake --preset fuzz`, clang with
# ASan + UBSan) and runs each for a while on a working copy of its seed corpus.
#
#   bash deploy/fuzz.sh [seconds per target, default 600] [target …]
#
# Targets are named as in fuzz/CMakeLists.txt without the fuzz_ prefix
# (gtimu nmea0183 novatel sbg_text navcal_csv record_reader turntable_record
# caltt3 terminal_stream gsim_imu_frame); all of them when none is given. Targets run one at a
# time. Working corpora grow in build/fuzz/corpus-work/<target> (the seeds in
# fuzz/corpus/ are only read), crash/timeout/OOM inputs are written to
# build/fuzz/artifacts/<target>/, full logs to build/fuzz/logs/<target>.log.
# Prints one line per target and exits non-zero if any target failed, naming
# the file that reproduces it (re-run: build/fuzz/fuzz/fuzz_<target> <file>).
# Installs clang from Debian packages if it is missing (root or sudo).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-600}"
[ $# -gt 0 ] && shift
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
  echo "usage: bash deploy/fuzz.sh [seconds per target, default 600] [target …]" >&2
  exit 2
fi

all_targets=(gtimu nmea0183 novatel sbg_text navcal_csv record_reader turntable_record caltt3 terminal_stream gsim_imu_frame flat_json)
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=("${all_targets[@]}")
for t in "${targets[@]}"; do
  ok=0; for a in "${all_targets[@]}"; do [ "$t" = "$a" ] && ok=1; done
  if [ "$ok" = 0 ]; then
    echo "navcal fuzz: unknown target '$t' (known: ${all_targets[*]})" >&2
    exit 2
  fi
done

# clang, its sanitizer/libFuzzer runtimes, and the build tools.
pkgs=(clang libclang-rt-dev cmake ninja-build)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "navcal fuzz: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO=sudo
  $SUDO apt-get update -q
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

build="$here/build/fuzz"
cd "$here"
cmake --preset fuzz >/dev/null
cmake --build "$build" -j2 --target $(printf 'fuzz_%s ' "${targets[@]}")

mkdir -p "$build/corpus-work" "$build/artifacts" "$build/logs"
# Recoverable UBSan checks in the libraries must stop the run too.
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"

failed=0
summary=()
for t in "${targets[@]}"; do
  exe="$build/fuzz/fuzz_$t"
  work="$build/corpus-work/$t"
  art="$build/artifacts/$t"
  log="$build/logs/$t.log"
  mkdir -p "$work" "$art"
  # Seeds join the working corpus; files already there (earlier finds) stay.
  [ -d "$here/fuzz/corpus/$t" ] && cp -n "$here/fuzz/corpus/$t"/* "$work"/ 2>/dev/null || true
  echo "navcal fuzz: fuzz_$t for ${seconds} s ..."
  rc=0
  "$exe" "$work" -max_total_time="$seconds" -max_len=4096 -timeout=10 -rss_limit_mb=2048 \
    -artifact_prefix="$art/" -print_final_stats=1 >"$log" 2>&1 || rc=$?
  execs="$(grep -Eo '^stat::number_of_executed_units: *[0-9]+' "$log" | grep -Eo '[0-9]+$' | tail -1 || true)"
  [ -n "$execs" ] || execs="$(grep -Eo '^#[0-9]+' "$log" | tail -1 | tr -d '#' || true)"
  [ -n "$execs" ] || execs="?"
  artifact="$(grep -Eo '(Test unit|artifact) written to [^ ]+' "$log" | tail -1 | awk '{print $NF}' || true)"
  if [ "$rc" = 0 ] && [ -z "$artifact" ]; then
    line="fuzz_$t: $execs executions in ${seconds} s, ok"
  else
    failed=1
    what="$(grep -Eo 'ERROR: (AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|libFuzzer)[^(]*' "$log" | head -1 || true)"
    [ -n "$what" ] || what="$(grep -Eo 'runtime error: .*' "$log" | head -1 || true)"
    [ -n "$what" ] || what="exit status $rc"
    line="fuzz_$t: $execs executions, FAILED ($what) input: ${artifact:-none written} log: $log"
  fi
  echo "$line"
  summary+=("$line")
done

echo "navcal fuzz: summary"
printf '  %s\n' "${summary[@]}"
exit "$failed"
