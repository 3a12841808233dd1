#!/usr/bin/env bash
# Regenerate the figures committed under docs/ (shown in the README) from a fresh
# `ii-manip reproduce` run. Usage, from anywhere:  scripts/make_figures.sh
# Set PYTHON to choose the interpreter in which ii_manip is installed (default: python3).
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

"${PYTHON:-python3}" -m ii_manip reproduce --out "$out"
for name in fig2_states.png fig3_estimates.png robustness.png; do
    cp "$out/$name" "$repo/docs/$name"
    echo "updated docs/$name"
done
# The README's region-of-attraction map: theta3 unknown to every controller.
"${PYTHON:-python3}" -m ii_manip roa --controllers ii bs ii_ext --grid 121 --no-progress \
    --out "$repo/docs/roa_theta3_unknown.png"
# The stiff "ii_ext" under Dormand–Prince and "auto" (about 15 minutes on two cores).
"${PYTHON:-python3}" "$repo/scripts/roa_methods.py" 61 "$repo/docs/roa_ii_ext_stiff.png"
