#!/usr/bin/env bash
# The browser tests (tests/web) drive Debian's Chromium through Playwright; install it when missing
# (never `playwright install`: the browser comes from the distribution).
set -euo pipefail
if [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "Chromium is missing and cannot be installed here (needs root and apt-get): apt-get install chromium" >&2
    exit 0  # the browser tests then fail with that message; everything else runs
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq chromium
fi
