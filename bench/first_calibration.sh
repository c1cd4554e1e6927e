#!/usr/bin/env bash
# A whole first calibration at the specification's durations (every item with
# its defaults: about 6.5 h of planned device time) on one virtual station, through the
# REST API as a LIMS drives it (the checklist answered as a client). Target: at
# most 90 s of wall time on two cores, i.e. at least 250x real time, every raw
# sample stored. Prints the device time of the record, the wall time, the
# ratio, and the sample counts of every stream.
#   bash bench/first_calibration.sh [path/to/navcal [virtual speed (default 400)]]
# NAVCAL_BENCH_TRACE=1 also prints each change of the job's message with its time.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
navcal="${1:-$here/build/release/app/navcal}"
speed="${2:-400}"
[ -x "$navcal" ] || { echo "no navcal at $navcal; build it: cmake --preset release && cmake --build --preset release" >&2; exit 2; }
command -v python3 > /dev/null || { echo "needs python3 for the client" >&2; exit 2; }
dir="$(mktemp -d)"
log="$dir/serve.log"
pid=""
cleanup() { [ -n "$pid" ] && kill "$pid" 2> /dev/null && wait "$pid" 2> /dev/null; rm -rf "$dir"; }
trap cleanup EXIT
token=$("$navcal" token create --data-dir "$dir/data" --role operator | head -n1)
"$navcal" serve --listen 127.0.0.1:0 --data-dir "$dir/data" --virtual-speed "$speed" > "$log" 2>&1 &
pid=$!
for _ in $(seq 100); do grep -q 'listening on' "$log" && break; sleep 0.1; done
port=$(sed -n 's/.*listening on http:\/\/127\.0\.0\.1:\([0-9]*\).*/\1/p' "$log" | head -n1)
[ -n "$port" ] || { cat "$log" >&2; exit 1; }
python3 - "$port" "$token" "$speed" <<'PY'
import json, os, sys, time, urllib.request
trace = os.environ.get("NAVCAL_BENCH_TRACE") == "1"
port, token, speed = sys.argv[1], sys.argv[2], float(sys.argv[3])
base = f"http://127.0.0.1:{port}/api/v1"
def call(method, path, body=None):
    req = urllib.request.Request(base + path, method=method, data=None if body is None else json.dumps(body).encode(),
                                 headers={"Authorization": "Bearer " + token, "Content-Type": "application/json"})
    with urllib.request.urlopen(req) as r:
        return json.loads(r.read() or b"null")
t0 = time.monotonic()
job = call("POST", "/jobs", {"station": "virtual-1", "kind": "first"})
jid = job["id"]
last = ""
analysing_at = None
while True:
    j = call("GET", f"/jobs/{jid}")
    if j["state"] == "analysing" and analysing_at is None:
        analysing_at = time.monotonic() - t0
    if j["state"] == "awaiting_operator":
        for p in call("GET", f"/jobs/{jid}/prompts")["prompts"]:
            if not p["answered"]:
                call("POST", f"/jobs/{jid}/prompts/{p['id']}", {"answer": "pass"})
    if j["state"] in ("done", "failed", "cancelled", "interrupted"):
        break
    if trace and j["message"] != last:
        last = j["message"]
        print(f"{time.monotonic() - t0:7.1f} s  {j['state']}: {last}", file=sys.stderr)
    time.sleep(0.2)
wall = time.monotonic() - t0
if j["state"] != "done":
    print(f"the job ended {j['state']}: {j['message']}", file=sys.stderr)
    sys.exit(1)
steps = call("GET", f"/jobs/{jid}/steps")["steps"]
if trace:
    # Each step's device time, and the device time that passed before it since
    # the step before (the runner's work between steps, at the station's speed).
    prev_end = None
    for s in steps:
        gap = "" if prev_end is None else f", {(s['t_start_ns'] - prev_end) * 1e-9:8.1f} s after the last"
        print(f"  step {s['seq']:3d} {s['item']:>14} run {s['run']} {s['kind']:>14}: "
              f"{(s['t_end_ns'] - s['t_start_ns']) * 1e-9:8.1f} s{gap}", file=sys.stderr)
        prev_end = s["t_end_ns"]
first = min(s["t_start_ns"] for s in steps if s["kind"] != "prompt")
lastt = max(s["t_end_ns"] for s in steps if s["kind"] != "prompt")
span_s = (lastt - first) * 1e-9
# The procedure's device time is the plan's (every item's settling, dwells,
# rate steps and scenarios); the record's span also holds the pauses between
# steps, which run longer than the plan when the station's clock runs ahead.
device_s = j["plan"]["planned_s"]
streams = call("GET", f"/jobs/{jid}/streams")["streams"]
print(f"first calibration at the specification's durations, virtual speed {speed:g}x: "
      f"{device_s / 3600:.2f} h of planned device time in {wall:.1f} s wall = {device_s / wall:.0f}x real time "
      f"(target >= 250x, <= 90 s); the record spans {span_s / 3600:.2f} h")
if analysing_at is not None:
    print(f"  acquisition {analysing_at:.1f} s, analysis {wall - analysing_at:.1f} s (wall, polled every 0.2 s)")
for s in streams:
    print(f"  {s['name']}: {s['count']} stored")
print(f"  {len(call('GET', f'/jobs/{jid}/results')['results'])} results")
PY
