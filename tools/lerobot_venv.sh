#!/usr/bin/env bash
# Build (once) a separate virtual environment holding the real `lerobot` package, used only to prove
# that the datasets UniDex writes are read by LeRobot (tests/test_lerobot_compat.py, CI).
#
#   tools/lerobot_venv.sh [VENV]      VENV defaults to $UNIDEX_LEROBOT_VENV, else <repo>/.venv-lerobot
#
# Why a separate venv: lerobot 0.4.4 (the newest release for Python 3.11) pins torch<2.11 and
# torchvision<0.26, which conflict with the project's torch==2.13.0; a plain `pip install lerobot`
# swaps torch for a 2.10 CUDA build (+7.5 GB). The recipe here is the lightest one that reads
# array datasets: torch==2.13.0 (CPU), `lerobot==0.4.4 --no-deps`, the few libraries its dataset
# code imports, and NO torchvision: tools/lerobot_check.py puts a small test-only stand-in for
# `torchvision.transforms` into sys.modules before importing lerobot (lerobot.datasets imports
# torchvision at module level but uses it only for image/video features, which we do not write).
#
# Idempotent: a stamp file inside the venv marks a finished build; a failed build leaves no stamp.
# Exit status 0 = ready. Set PYTHON to choose the interpreter (default python3.11, else python3).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
venv="${1:-${UNIDEX_LEROBOT_VENV:-$repo/.venv-lerobot}}"
stamp="$venv/.unidex-lerobot-ok"
recipe="lerobot==0.4.4 torch==2.13.0 r1"

if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$recipe" ] && [ -x "$venv/bin/python" ]; then
    echo "lerobot venv ready: $venv"
    exit 0
fi

py="${PYTHON:-}"
if [ -z "$py" ]; then
    if command -v python3.11 >/dev/null 2>&1; then py=python3.11; else py=python3; fi
fi
"$py" -c 'import sys; sys.exit(0 if sys.version_info[:2] >= (3, 10) else "lerobot 0.4.4 needs Python >= 3.10")'

start=$(date +%s)
rm -rf "$venv"
"$py" -m venv "$venv"
pip=("$venv/bin/python" -m pip install --quiet --disable-pip-version-check --retries 2)
# torch first and pinned, or pip resolves a multi-GB CUDA build
"${pip[@]}" "torch==2.13.0"
"${pip[@]}" --no-deps "lerobot==0.4.4"
# what lerobot.datasets imports (from lerobot 0.4.4's own pins), minus torch/torchvision/torchcodec
"${pip[@]}" "torch==2.13.0" \
    "datasets>=4.0.0,<5.0.0" "huggingface-hub>=0.34.2,<0.36.0" "av>=15.0.0,<16.0.0" \
    "packaging>=24.2,<26.0" "jsonlines>=4.0.0,<5.0.0" "draccus==0.10.0" "einops>=0.8.0,<0.9.0" \
    "termcolor>=2.4.0,<4.0.0" "accelerate>=1.10.0,<2.0.0" "deepdiff>=7.0.1,<9.0.0" "pillow" "pandas" "pyarrow"
"$venv/bin/python" "$here/lerobot_check.py" --import-only
echo "$recipe" > "$stamp"
echo "lerobot venv built in $(( $(date +%s) - start )) s: $venv"
