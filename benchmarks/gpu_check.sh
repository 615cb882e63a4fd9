#!/usr/bin/env bash
# Issue 7's GPU checks in one go, from the repository root, on a machine with a CUDA device (none was
# available when these paths were written, so they are unmeasured): the CUDA-graph and packed-run
# equality tests, then the benchmark (paper-size K=16 packs, eager and CUDA-graphed, against runs alone).
set -uxo pipefail
python -m pytest -q -p no:cacheprovider -m "slow or not slow" tests/test_speed_paths.py tests/test_packed.py -k "cuda or gpu"
python -m recipe.cli bench --quick --json --device cuda
