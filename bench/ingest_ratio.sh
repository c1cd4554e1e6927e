#!/usr/bin/env bash
# Raw-sample ingest into SQLite, measured side by side in one run of the
# benchmark binary: the record store (blocks of 1000 samples, a transaction
# each, synchronous=FULL) against plain prepared inserts of one row per sample
# in one transaction. Target: store / plain >= 0.5.
#   bash bench/ingest_ratio.sh [path/to/navcal_bench]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bench="${1:-$here/build/bench/bench/navcal_bench}"
[ -x "$bench" ] || { echo "no benchmark binary at $bench; build it: cmake --preset bench && cmake --build --preset bench" >&2; exit 2; }
out="$("$bench" --benchmark_filter='BM_RecordStoreIngest|BM_PlainPreparedInserts' --benchmark_format=json 2> /dev/null)"
rate() {  # items_per_second of the benchmark whose name starts with $1
  echo "$out" | awk -v name="\"$1" '$1 == "\"name\":" && index($2, name) == 1 { f = 1 }
    f && $1 == "\"items_per_second\":" { gsub(/[^0-9.e+-]/, "", $2); print $2; exit }'
}
store=$(rate BM_RecordStoreIngest)
plain=$(rate BM_PlainPreparedInserts)
awk -v s="$store" -v p="$plain" 'BEGIN { printf "record store %.0f samples/s, plain prepared inserts %.0f samples/s: store / plain = %.2f (target >= 0.5)\n", s, p, s / p }'
