#!/usr/bin/env bash
# Installs Debian's chromium for the report's headless-browser test (tests/analysis/test_report_html.py)
# when /usr/bin/chromium is missing and we are root.  Never fails the build: exit 0 otherwise
# (the test then skips with the reason).
set -u
if [ -x /usr/bin/chromium ]; then
    echo "chromium present: $(/usr/bin/chromium --version 2>/dev/null | head -1)"
    exit 0
fi
if [ "$(id -u)" != "0" ]; then
    echo "chromium missing and not root: not installing (the browser test will skip)"
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "chromium missing and no apt-get: not installing (the browser test will skip)"
    exit 0
fi
export DEBIAN_FRONTEND=noninteractive
apt-get install -y --no-install-recommends chromium >/tmp/install-chromium.log 2>&1 \
  || { apt-get update >>/tmp/install-chromium.log 2>&1 && \
       apt-get install -y --no-install-recommends chromium >>/tmp/install-chromium.log 2>&1; } \
  || { echo "chromium install failed (see /tmp/install-chromium.log): the browser test will skip"; exit 0; }
echo "chromium installed: $(/usr/bin/chromium --version 2>/dev/null | head -1)"
exit 0
