#!/usr/bin/env bash
# Sets up everything from nothing on Debian 12 as root: Debian packages, a virtualenv with the project,
# then every build step in ci/setup.d/ (in name order). Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${LEAD_HIL_VENV:-.venv}

APT_PACKAGES=(python3 python3-venv python3-pip git)
for f in ci/setup.d/*.apt; do
    [ -e "$f" ] && mapfile -t -O "${#APT_PACKAGES[@]}" APT_PACKAGES < <(grep -v '^\s*#' "$f" | grep -v '^\s*$')
done
missing=()
for p in "${APT_PACKAGES[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ "${#missing[@]}" -gt 0 ]; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -c ci/constraints.txt -e ".[all]"

for f in ci/setup.d/*.sh; do
    [ -e "$f" ] && LEAD_HIL_VENV="$VENV" bash "$f"
done
echo "setup done: $VENV"
