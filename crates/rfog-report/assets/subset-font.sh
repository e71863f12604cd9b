#!/usr/bin/env bash
# Regenerates rfog-sans.ttf, the font embedded in every plot and report: DejaVu Sans (Debian
# package fonts-dejavu-core) cut down to the characters rfog writes, without hinting and without
# kerning (plot layout uses the plain advance widths). Needs fonttools (pip install fonttools).
# After a change, run the snapshot tests with UPDATE_SNAPSHOTS=1 and review the diff.
set -euo pipefail
cd "$(dirname "$0")"
pyftsubset /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf \
  --unicodes="U+0020-007E,U+00B0,U+00B1,U+00B2,U+00B3,U+00B5,U+00B7,U+00B9,U+00D7,U+00E9,U+0302,\
U+0394,U+03A9,U+03B1,U+03B4,U+03BA,U+03BB,U+03BC,U+03C0,U+03C3,U+03C4,U+03C9,\
U+2013,U+2014,U+2019,U+2026,U+2030,U+207B,U+2212,U+221A,U+2248,U+2264,U+2265,U+2713,U+2717" \
  --layout-features='' --no-hinting --name-IDs='*' --name-legacy --drop-tables+=FFTM \
  --output-file=rfog-sans.ttf
cp /usr/share/doc/fonts-dejavu-core/copyright DEJAVU-LICENSE
