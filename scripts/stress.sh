#!/usr/bin/env bash
# The DDS tests under load: two busy processes keep both cores at work beside the suite, RUNS times,
# with stale Fast DDS files in /dev/shm (a killed participant's, made first). Each run's failures and
# durations go to runs/stress/run<N>.xml; the summary line per run is printed. Use before a change to
# the node or the test harness lands:  make test-stress  (RUNS=5 make test-stress)
set -uo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
RUNS=${RUNS:-3}
TESTS=${TESTS:-"test/test_node.py test/test_hardening.py test/test_bag.py test/test_client.py test/test_demo.py test/test_estimate.py test/test_library.py test/test_shm.py"}
mkdir -p runs/stress
# its own DDS domain on this host only, as the suite's processes have (conftest)
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$((100 + $$ % 100))} ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# a participant killed before it closes: its files stay in /dev/shm as a crashed node's do
$PY -c "import os, rclpy; rclpy.init(); rclpy.create_node('stale_maker'); os.kill(os.getpid(), 9)" || true
busy=()
for _ in 1 2; do $PY -c "while True: pass" & busy+=($!); done
trap 'kill "${busy[@]}" 2>/dev/null' EXIT
fail=0
for n in $(seq 1 "$RUNS"); do
  $PY -m pytest -q --timeout=300 -p no:cacheprovider --junitxml="runs/stress/run$n.xml" --durations=5 $TESTS \
    > "runs/stress/run$n.log" 2>&1 || fail=1
  echo "run $n: $(tail -1 "runs/stress/run$n.log")"
  grep -E "^FAILED|^ERROR" "runs/stress/run$n.log" || true
done
exit $fail
