#!/usr/bin/env bash
# Fuzz the compiled row decoder with libFuzzer, ASan and UBSan (clang; Debian: clang-14 libfuzzer-14-dev).
#   tests/fuzz/run.sh [SECONDS] [PYTHON]      (default 600 s, the venv's python)
set -euo pipefail
cd "$(dirname "$0")"
SECONDS_TO_RUN=${1:-600}
PY=${2:-../../.venv/bin/python}
CC=${CC:-$(command -v clang || command -v clang-14)}
INC=$($PY -c "import sysconfig; print(sysconfig.get_paths()['include'])")
LIBDIR=$($PY -c "import sysconfig; print(sysconfig.get_config_var('LIBDIR'))")
VER=$($PY -c "import sys; print(f'{sys.version_info[0]}.{sys.version_info[1]}')")
OUT=${FUZZ_OUT:-/tmp/boatbench-fuzz}
mkdir -p "$OUT/corpus" "$OUT/crashes"
$CC -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -I"$INC" fuzz_rowjson.c \
    -L"$LIBDIR" -Wl,-rpath,"$LIBDIR" -lpython"$VER" -lm -o "$OUT/fuzz_rowjson"
$PY seeds.py "$OUT/seeds"
ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 PYTHONHOME=$($PY -c "import sys; print(sys.base_prefix)") \
    "$OUT/fuzz_rowjson" -max_total_time="$SECONDS_TO_RUN" -max_len=4096 -dict=rowjson.dict \
    -artifact_prefix="$OUT/crashes/" "$OUT/corpus" "$OUT/seeds"
