#!/usr/bin/env bash
# An independent MCAP reader (TypeScript) for the recording tests: Node.js from Debian if the machine
# has none, then the pinned packages of ci/mcap-js.
set -euo pipefail
cd "$(dirname "$0")/../mcap-js"
if ! command -v npm >/dev/null 2>&1; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends nodejs npm
fi
[ -d node_modules/@mcap/core ] || npm ci --silent --no-audit --no-fund
