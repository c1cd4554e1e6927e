#!/usr/bin/env bash
# End to end from a file: `navcal analyze allan` on a 1 h, 2 kHz two-column CSV
# (7.2 M rows, time_s and gyro_z_dps, about 190 MB). Targets: ≤ 0.5 s wall on two
# cores and ≤ 400 MB of memory. Measured side by side in the same run: reading the
# file with `cat` (the page cache's speed, what "at the speed of the disk" means
# here) and, when it exists, another navcal given as the second argument (e.g. a
# build of the previous commit). Prints each wall time, the maximum resident
# memory and the ratios.
#   bash bench/analyze_allan_file.sh [path/to/navcal [path/to/other/navcal]]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
navcal="${1:-$here/build/release/app/navcal}"
other="${2:-}"
[ -x "$navcal" ] || { echo "no navcal at $navcal; build it: cmake --preset release && cmake --build --preset release" >&2; exit 2; }
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
# White rate noise about the earth-rate share of a level gyro, deterministic.
awk 'BEGIN { srand(1); print "time_s,gyro_z_dps";
  for (i = 0; i < 7200000; ++i) printf "%.6f,%.12f\n", i * 0.0005, 0.0021 + 0.01 * (rand() + rand() + rand() - 1.5) }' \
  > "$dir/static.csv"
size=$(du -m "$dir/static.csv" | cut -f1)
cat "$dir/static.csv" > /dev/null  # warm the page cache for every contender alike
run() {  # wall seconds and max RSS (MB) of one run of "$@"
  /usr/bin/time -f '%e %M' -o "$dir/t" "$@" > "$dir/out" 2> /dev/null
  read -r wall rss_kb < "$dir/t"
  echo "$wall $((rss_kb / 1024))"
}
best() {  # the fastest of three runs (the machine's speed drifts)
  local b="" r
  for _ in 1 2 3; do
    r=$(run "$@")
    if [ -z "$b" ] || awk -v a="${r%% *}" -v c="${b%% *}" 'BEGIN { exit !(a < c) }'; then b="$r"; fi
  done
  echo "$b"
}
read -r cat_wall _ <<< "$(best cat "$dir/static.csv")"
read -r wall rss <<< "$(best "$navcal" analyze allan --input "$dir/static.csv" --column gyro_z_dps --json)"
printf 'analyze allan, 7.2 M rows (%d MB): %.2f s wall, %d MB max RSS; wall / target (0.5 s) = %.2f, memory / target (400 MB) = %.2f\n' \
  "$size" "$wall" "$rss" "$(awk -v w="$wall" 'BEGIN { print w / 0.5 }')" "$(awk -v m="$rss" 'BEGIN { print m / 400 }')"
printf 'cat of the same file: %.2f s; analyze allan / cat = %.1f\n' "$cat_wall" "$(awk -v w="$wall" -v c="$cat_wall" 'BEGIN { print (c > 0 ? w / c : 0) }')"
if [ -n "$other" ] && [ -x "$other" ]; then
  read -r owall orss <<< "$(best "$other" analyze allan --input "$dir/static.csv" --column gyro_z_dps --json)"
  printf '%s: %.2f s wall, %d MB max RSS; this one / that one = %.2f\n' "$other" "$owall" "$orss" \
    "$(awk -v w="$wall" -v o="$owall" 'BEGIN { print w / o }')"
fi
