#!/usr/bin/env bash
# End to end from files: `navcal analyze nav` on a 1 h truth at 200 Hz and three
# 1 h terminal CSVs (each the truth shifted by half an epoch, with a bias and noise
# on the height). Target: ≤ 0.8 s (inputs parsed side by side, the truth once).
# Prints the wall and CPU time and the ratio of the wall time to the target.
#   bash bench/analyze_nav_files.sh [path/to/navcal]   (default: the release build)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
navcal="${1:-$here/build/release/app/navcal}"
[ -x "$navcal" ] || { echo "no navcal at $navcal; build it: cmake --preset release && cmake --build --preset release" >&2; exit 2; }
dir="$(mktemp -d)"
trap 'rm -rf "$dir"' EXIT
cat > "$dir/s.json" <<'JSON'
{"start": {"gps_week": 2300, "gps_tow_s": 345600},
 "initial": {"lat_deg": 34.2, "lon_deg": 108.9, "height_m": 420, "speed_mps": 15,
             "roll_deg": 0, "pitch_deg": 0, "heading_deg": 30},
 "segments": [{"type": "heading", "duration_s": 120, "change": 360},
              {"type": "accelerate", "duration_s": 600, "change": 5},
              {"type": "heading", "duration_s": 240, "change": -720},
              {"type": "accelerate", "duration_s": 2640, "change": -5}]}
JSON
"$navcal" scenario --scenario "$dir/s.json" --rate-hz 200 --out "$dir/truth.csv" > /dev/null 2>&1
for k in 1 2 3; do
  # Columns: gps_week, gps_tow_s, lat_deg, lon_deg, height_m, …; the last row would
  # fall after the truth's end once shifted, so it is left out.
  awk -F, -v OFS=, -v k="$k" 'BEGIN { srand(k) } NR == 1 { print; next }
    { rows[NR] = $0 } END {
      for (i = 2; i < NR; ++i) { $0 = rows[i]; $2 = sprintf("%.4f", $2 + 0.0025);
        $5 = sprintf("%.4f", $5 + 0.1 * k + 0.05 * (rand() + rand() + rand() - 1.5)); print } }' \
    "$dir/truth.csv" > "$dir/t$k.csv"
done
size=$(du -m "$dir/t1.csv" | cut -f1)
TIMEFORMAT='%R %U %S'
{ time "$navcal" analyze nav --truth "$dir/truth.csv" --terminal "$dir/t1.csv" --terminal "$dir/t2.csv" \
    --terminal "$dir/t3.csv" --json > "$dir/out.json" 2> /dev/null; } 2> "$dir/time"
read -r wall user sys < "$dir/time"
awk -v w="$wall" -v u="$user" -v s="$sys" -v m="$size" 'BEGIN {
  printf "analyze nav, 1 h truth + three 1 h terminal CSVs (%d MB each) at 200 Hz: %.2f s wall, %.2f s CPU; wall / target (0.8 s) = %.2f\n", m, w, u + s, w / 0.8 }'
