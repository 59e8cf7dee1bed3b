#!/usr/bin/env bash
# Build the documentation site into docs/_build/html, warnings as errors.
#   scripts/build_docs.sh            install ".[docs]" into the active Python, then build
#   scripts/build_docs.sh --no-install   build only (the docs extra is already installed)
# The build executes the gallery examples (examples/plot_*.py); a cold numba cache adds one compile (~30-40 s).
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ "${1:-}" != "--no-install" ]]; then
    python -m pip install --quiet ".[docs]"
fi
export MPLBACKEND=Agg
python -m sphinx -W --keep-going -b html docs docs/_build/html
echo "docs built: docs/_build/html/index.html"
