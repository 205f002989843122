#!/usr/bin/env bash
# Load on the REST API while a job runs: `robotsmith serve` (every role, one sim worker)
# on a Postgres schema of its own, a quick job submitted over REST, then wrk with 100
# connections for 30 s on GET /v1/jobs/{id}. Prints requests per second, the latency
# distribution (p99 is the goal's figure: under 20 ms, with no errors) and the job's state
# before and after, to show it ran throughout.
# Usage: bench/api_load.sh [SECONDS] [CONNECTIONS]   (ROBOTSMITH_BIN: the binary; the
# release build by default, built if missing). Needs Debian's wrk (installed if missing).
# API_LOAD_SPLIT=1 runs the sim worker as its own process at nice 10, as a fleet has it on
# other machines (on 2 cores, the rollout thread otherwise takes one from the API and wrk);
# WRK_THREADS (2) sets wrk's threads.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

seconds="${1:-30}"
connections="${2:-100}"
target="${CARGO_TARGET_DIR:-target}"
bin="${ROBOTSMITH_BIN:-$target/release/robotsmith}"
[ -x "$bin" ] || cargo build --release --locked -p robotsmith
command -v wrk >/dev/null || { apt-get update -qq && apt-get install -y -qq wrk; }

schema="api_load_$$"
pg="postgres://postgres@127.0.0.1:5432/test"
psql -q "$pg" -c "CREATE SCHEMA $schema"
url="$pg?options[search_path]=$schema"
work="$(mktemp -d)"
server=""
cleanup() {
  [ -n "$server" ] && kill "$server" 2>/dev/null
  [ -n "$worker" ] && kill "$worker" 2>/dev/null
  wait 2>/dev/null
  psql -q "$pg" -c "DROP SCHEMA $schema CASCADE"
  rm -rf "$work"
}
trap cleanup EXIT

token="$("$bin" token create --name load --rate-per-minute 100000000 --database-url "$url")"
roles=()
worker=""
if [ "${API_LOAD_SPLIT:-0}" = 1 ]; then
  roles=(--services api,designer,geometry,render,orchestrator)
  XDG_RUNTIME_DIR=/tmp nice -n 10 "$bin" serve --services sim-worker --database-url "$url" \
    --grpc 127.0.0.1:0 --metrics 127.0.0.1:0 >"$work/worker.out" 2>"$work/worker.log" &
  worker=$!
fi
XDG_RUNTIME_DIR=/tmp "$bin" serve "${roles[@]}" --database-url "$url" --http 127.0.0.1:0 \
  --grpc 127.0.0.1:0 --metrics 127.0.0.1:0 --artifacts "$work/artifacts" >"$work/out" 2>"$work/log" &
server=$!
for _ in $(seq 1 200); do grep -q "^serving " "$work/out" 2>/dev/null && break; sleep 0.1; done
addr="$(sed -n 's/^http listening on \([^ ]*\).*/\1/p' "$work/out")"
[ -n "$addr" ] || { cat "$work/log"; echo "error: serve did not start" >&2; exit 1; }
auth="Authorization: Bearer $token"
job="$(curl -sf -X POST "http://$addr/v1/tasks" -H "$auth" -H 'content-type: application/json' \
  -d '{"task": "reach", "options": {"generations": 6, "population": 4}}' |
  python3 -c 'import json, sys; print(json.load(sys.stdin)["job_id"])')"
state() { curl -sf "http://$addr/v1/jobs/$job" -H "$auth" |
  python3 -c 'import json, sys; j = json.load(sys.stdin); print(j["state"], j["stage"], "generations", j["generations_done"])'; }
sleep 2
echo "== job $job before: $(state)"
echo "== wrk: $connections connections, $seconds s, GET /v1/jobs/$job ($(basename "$bin"), $(nproc) cores)"
wrk -t"${WRK_THREADS:-2}" -c"$connections" -d"${seconds}s" --latency -H "$auth" "http://$addr/v1/jobs/$job" | tee "$work/wrk"
echo "== job $job after: $(state)"
if grep -q "Non-2xx" "$work/wrk"; then echo "error: some answers were not 2xx" >&2; exit 1; fi
