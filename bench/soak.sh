#!/usr/bin/env bash
# Soak test of linkaged: the load mix of bench/load.sh (reads, candidate searches,
# commits, undos) at a moderate, steady load for LK_SOAK_SECONDS (default 1800): 16
# connections, each waiting LK_SOAK_DELAY_MS (25) between requests. Prints the daemon's
# RSS every 30 s, then start, peak and end; memory should stay flat.
export LK_LOAD_SECONDS=${LK_SOAK_SECONDS:-1800}
export LK_LOAD_CONNECTIONS=${LK_SOAK_CONNECTIONS:-16}
export LK_LOAD_DELAY_MS=${LK_SOAK_DELAY_MS:-25}
export LK_LOAD_RSS_EVERY=${LK_SOAK_RSS_EVERY:-30}
exec "$(dirname "$0")/load.sh"
