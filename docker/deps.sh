#!/bin/sh
# Install the Debian packages that docker/packages.txt lists for the given kinds
# (build, test, bench). As root, missing packages are installed with apt-get; otherwise
# the exact apt-get line is printed and the script fails.
# Usage: docker/deps.sh KIND...
set -eu
here=$(dirname "$0")
missing=""
for kind in "$@"; do
    for pkg in $(awk -v k="$kind" '!/^#/ && $1 == k { print $2 }' "$here/packages.txt"); do
        cmd=$(awk -v k="$kind" -v p="$pkg" '$1 == k && $2 == p { print $3 }' "$here/packages.txt")
        if [ -n "$cmd" ] && command -v "$cmd" >/dev/null 2>&1; then
            continue
        fi
        if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "ok installed"; then
            missing="$missing $pkg"
        fi
    done
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ]; then
    echo "deps: installing$missing" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends $missing >/dev/null
else
    echo "deps: missing Debian packages. Run as root:" >&2
    echo "  apt-get update && apt-get install -y$missing" >&2
    exit 1
fi
