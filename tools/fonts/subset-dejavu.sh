#!/bin/bash
# Makes crates/ttmr-cli/fonts/DejaVuSans-ttmr.ttf, the font the PDF and PNG figures are set in:
# DejaVu Sans 2.37 (Debian's fonts-dejavu-core) cut down to the characters the figures use —
# Latin, Greek (θ, Δ, τ, ω), combining marks (τ̄), punctuation, super- and subscripts (10⁻⁶),
# arrows, mathematical operators (−), geometric shapes (■ ●) and ✕ — 134 kB instead of 760 kB.
# Needs fonttools (pip install fonttools). The font's licence is crates/ttmr-cli/fonts/LICENSE.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
pyftsubset /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf \
  --unicodes="U+0020-007E,U+00A0-00FF,U+0300-036F,U+0370-03FF,U+2000-206F,U+2070-209F,U+2190-21FF,U+2200-22FF,U+25A0-25FF,U+2715" \
  --layout-features='*' --output-file="$root/crates/ttmr-cli/fonts/DejaVuSans-ttmr.ttf"
