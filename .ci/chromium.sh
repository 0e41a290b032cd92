#!/usr/bin/env bash
# Install Debian's Chromium (as root, with apt-get) for tests/test_docs.py, which checks in a headless browser
# that the built docs render their equations offline. A failed install only skips that test.
set -uo pipefail
if ! command -v chromium >/dev/null 2>&1; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >&2 \
        || echo "chromium could not be installed: tests/test_docs.py will skip" >&2
fi
