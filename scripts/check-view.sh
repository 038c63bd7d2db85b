#!/usr/bin/env bash
# The inspection workstation in a real browser: simulate the small preset,
# `run` it, start `tunnelrecon view`, and drive the app with headless
# Chromium (Debian's package, through Playwright; no browser download):
# the app opens; ortho tiles render at two zoom levels (screenshots not
# blank); a length clicked between two known pixels equals `measure`'s
# within 0.1 mm; an annotation survives a restart of the server; nothing is
# loaded from outside the server.
# Usage: scripts/check-view.sh
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/view-check
py=target/pyenv/bin/python
[ -x "$py" ] || python3 -m venv target/pyenv
"$py" -m pip install --quiet --disable-pip-version-check playwright pillow
scripts/small-run.sh "$out"
"$py" -u scripts/check_view.py target/release/tunnelrecon "$out"
