#!/usr/bin/env bash
# Install Debian's chromium + chromium-driver (used by
# tests/browser.py and tests/test_browser.py).
# Idempotent: exits immediately when both binaries are already present.
set -euo pipefail

need=()
[ -x /usr/bin/chromium ] || need+=(chromium)
[ -x /usr/bin/chromedriver ] || need+=(chromium-driver)

if [ ${#need[@]} -eq 0 ]; then
  echo "chromium and chromedriver already installed:" \
       "$(/usr/bin/chromium --version 2>/dev/null || true)"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "error: need root (or sudo) to apt-get install ${need[*]}" >&2
    exit 1
  fi
fi

export DEBIAN_FRONTEND=noninteractive
echo "Installing: ${need[*]}"
$SUDO apt-get update -q
# Install both so their versions match (chromedriver must equal chromium).
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
  chromium chromium-driver

for b in /usr/bin/chromium /usr/bin/chromedriver; do
  if [ ! -x "$b" ]; then
    echo "error: $b still missing after apt-get install" >&2
    exit 1
  fi
done
/usr/bin/chromium --version 2>/dev/null || true
/usr/bin/chromedriver --version || true
