#!/bin/sh
# kill -9 fault test (tests/faults/kill9.py) at CI size; `make faults` runs it larger.
exec python3 "$(dirname "$0")/kill9.py" --kills "${LK_FAULT_KILLS:-8}" --jobs "${LK_FAULT_JOBS:-4}" --evals 300
