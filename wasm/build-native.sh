#!/usr/bin/env bash
# Native build of the C++ core: the shared library the training scripts and native tests load,
# and the native CLI used to check native/WASM agreement. Same sources and float flags as WASM.
# -fno-math-errno -fno-trapping-math change no value (errno and FP-exception flags only); without them
# GCC will not vectorise the HOG gradient loop (sqrt may set errno, selects might trap).
set -euo pipefail
cd "$(dirname "$0")/.."
out=build/native
mkdir -p "$out"
CXX=${CXX:-g++}
FLAGS=(-O3 -std=c++17 -ffp-contract=off -fno-fast-math -fno-math-errno -fno-trapping-math -Wall -Wextra -Iwasm/src)
srcs=(wasm/src/*.cpp)
"$CXX" "${FLAGS[@]}" -fPIC -shared "${srcs[@]}" -o "$out/libaumotion.so"
if [ -f wasm/tools/native_track.cpp ]; then
  "$CXX" "${FLAGS[@]}" "${srcs[@]}" wasm/tools/native_track.cpp -o "$out/native_track"
  # The same without any vectorisation, hand-written (AUMOTION_SCALAR: the SIMD paths of hog.cpp and
  # int_regression.cpp off) or by the compiler: the parity test's scalar reference (tests/core-parity.test.js).
  "$CXX" "${FLAGS[@]}" -DAUMOTION_SCALAR -fno-tree-vectorize -fno-tree-slp-vectorize "${srcs[@]}" wasm/tools/native_track.cpp -o "$out/native_track_scalar"
fi
echo "built $out"
