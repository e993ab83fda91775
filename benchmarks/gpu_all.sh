#!/usr/bin/env bash
# Device call 2 (call 1: `bash .devwarp/a/stage.sh` carrying .devwarp/a); carry .devwarp/b and .whl.
# The CUDA tests and benchmark (benchmarks/gpu_run.sh), then the layout experiment (benchmarks/gpu_variants.py).
set -u
bash benchmarks/gpu_run.sh
export PYTHONPATH="$PWD:/tmp/site:$HOME/devwarp/site:${PYTHONPATH:-}" PYTHONUNBUFFERED=1
mkdir -p "$OUT/variants"
timeout 240 python3 benchmarks/gpu_variants.py --out "$OUT/variants" 2>&1 | tee "$OUT/variants/variants.log" \
  | grep -E "^ *[0-9]+ |FAILED|Error" | tail -60
