#!/usr/bin/env bash
# The synthetic label source, end to end: the synth head from the anny wheel, the renders (headless
# Chromium), then the real tracker and crop on every render. Outputs in .cache/au/synth/ (git-ignored).
# The defaults rebuild the set the shipped model was trained on (seed 1, 38,000 training renders: 18,000
# sparse expressions, then 20,000 dense ones; 6 held-out identities x 24 AUs x 15 ramp frames). About 55 min
# on 2 cores (rendering ~14 images/s, tracking ~130/s).
set -euo pipefail
cd "$(dirname "$0")/../../.."
test -f build/native/libaumotion.so || bash wasm/build-native.sh
test -f .cache/anny/anny-0.6.2-py3-none-any.whl || node models/avatar/build_avatar.js --check  # fetches the wheel
node models/au/synth/build_synth_head.js
node models/au/synth/render_synth.js --set val --identities 6
node models/au/synth/render_synth.js --set train --count 38000 --seed 1
python3 models/au/synth/build_synth_dataset.py --set val
python3 models/au/synth/build_synth_dataset.py --set train
