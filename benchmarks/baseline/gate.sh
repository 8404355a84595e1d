#!/usr/bin/env bash
# This repository's regression gate: a small benchmark suite gated against the baseline store
# kept beside this script, on errors and failures only (times differ between machines).
#
#   bash benchmarks/baseline/gate.sh            run the suite into $OUT (default results/ci), gate it
#   bash benchmarks/baseline/gate.sh --refresh  replace the baseline by a fresh run (after a change
#                                               meant to alter results, or a new engine version)
#
# Writes $OUT/results.sqlite, $OUT/index.html (the dashboard), $OUT/gate.xml (JUnit) and
# $OUT/gate.md (Markdown summary). Exit status: the gate's (0 clean, 1 regression, 2 bad usage).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
impactbench="$root/.venv/bin/impactbench"
out="${OUT:-$root/results/ci}"
suite=(--n 3 --presets default,accurate --repeats 1 --seed 0)

if [ "${1:-}" = "--refresh" ]; then
    fresh="$(mktemp -d)"
    "$impactbench" bench "${suite[@]}" --out "$fresh" > "$fresh/bench.log"
    cp "$fresh/results.sqlite" "$here/results.sqlite"
    rm -rf "$fresh"
    echo "baseline refreshed: $here/results.sqlite"
    exit 0
fi

rm -rf "$out"
mkdir -p "$out"
"$impactbench" bench "${suite[@]}" --out "$out" > "$out/bench.log"
"$impactbench" gate "$here/results.sqlite" "$out" --no-time --tolerances "$here/gate.toml" \
    --junit "$out/gate.xml" --markdown "$out/gate.md"
