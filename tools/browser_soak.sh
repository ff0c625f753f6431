#!/usr/bin/env bash
# The browser tests RUNS times in a row (default 5) beside one CPU-bound process per core, stopping
# at the first failure: the proof of docs/TESTING.md ("Browser tests under load") that they hold
# on a loaded machine. Run after `make test-setup`. Each run's summary and time go to
# test-artifacts/browser-soak.log.
#   tools/browser_soak.sh [RUNS] [pytest selection, default: -m browser]
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
shift || true
selection=("$@")
[ ${#selection[@]} -gt 0 ] || selection=(-m browser)
mkdir -p test-artifacts
log=test-artifacts/browser-soak.log
burners=()
stop_burners() { for pid in "${burners[@]}"; do kill "$pid" 2>/dev/null || true; done; }
trap stop_burners EXIT
for _ in $(seq "$(nproc)"); do
    python3 -c 'while True: pass' &
    burners+=($!)
done
echo "$(date -Is) ${runs} runs of: pytest ${selection[*]}, beside ${#burners[@]} CPU-bound processes" | tee -a "$log"
for i in $(seq "$runs"); do
    started=$(date +%s)
    if CI=true .venv/bin/python -m pytest -q -p no:cacheprovider "${selection[@]}" > "test-artifacts/browser-soak-$i.out" 2>&1; then
        status=passed
    else
        status=FAILED
    fi
    echo "$(date -Is) run $i: $status in $(( $(date +%s) - started )) s, load $(cut -d' ' -f1 /proc/loadavg): $(tail -1 "test-artifacts/browser-soak-$i.out")" | tee -a "$log"
    [ "$status" = passed ] || exit 1
done
