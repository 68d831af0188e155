#!/usr/bin/env bash
# WebAssembly build of the C++ core with emscripten (Debian's emscripten 3.1.6 works):
#   wasm/dist/aumotion_core.js   ES module factory (environment web,worker,node)
#   wasm/dist/aumotion_core.wasm
# The same sources and float flags as wasm/build-native.sh, so both builds give the same landmarks.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v emcc >/dev/null || { echo "emcc not found: apt-get install -y emscripten node-acorn" >&2; exit 1; }
export NODE_PATH=${NODE_PATH:-/usr/share/nodejs}
mkdir -p wasm/dist
srcs=$(ls wasm/src/*.cpp | grep -v capi_train.cpp)
exports='["_malloc","_free","_au_result_size","_au_abi_json","_au_tracker_create","_au_tracker_destroy","_au_tracker_error",
"_au_tracker_load_sdm","_au_tracker_load_detector","_au_tracker_frame_buffer","_au_tracker_result",
"_au_tracker_process","_au_tracker_fit_box","_au_tracker_track","_au_tracker_acquire","_au_tracker_reset","_au_tracker_set_option",
"_au_tracker_set_intrinsics","_au_solve_pose","_au_mean_face3d","_au_tracker_crop","_au_tracker_yuv_buffer","_au_tracker_load_yuv","_au_tracker_frame_rgba","_au_yuv_planes"]'
# -lexports.js (emscripten's exported-function library; nothing of it is linked unless called) is there for
# its side effect: the .wasm keeps its import and export names instead of minified ones, so the .js of one
# build refuses another build's .wasm by name (web/src/core.js instantiatePair) instead of calling the
# wrong functions (that gave a false OUT_OF_MEMORY).
emcc -O3 -std=c++17 -ffp-contract=off -fno-fast-math -fno-math-errno -fno-trapping-math -msimd128 -Iwasm/src $srcs \
  -o wasm/dist/aumotion_core.js \
  -lexports.js -sMODULARIZE=1 -sEXPORT_ES6=1 -sEXPORT_NAME=createAumotionCore -sENVIRONMENT=web,worker \
  -sALLOW_MEMORY_GROWTH=1 -sINITIAL_MEMORY=33554432 -sMAXIMUM_MEMORY=1073741824 \
  -sFILESYSTEM=0 -sASSERTIONS=0 -sDYNAMIC_EXECUTION=0 -sINCOMING_MODULE_JS_API='["wasmBinary","locateFile","instantiateWasm"]' \
  -sEXPORTED_FUNCTIONS="$(echo $exports | tr -d '\n ')" -sEXPORTED_RUNTIME_METHODS='["HEAPU8","HEAPF32"]'
ls -l wasm/dist
