#!/usr/bin/env bash
# Convert every animated glTF asset of the data set ($SAC_DATA, default ../shared/data) at the
# defaults, decode it, and check in three.js that the decoded file plays like its source, clip
# by clip (tools/decode_check.mjs, 3.5 % of the diagonal). Assets whose animation deforms no
# mesh (rigid node animation only) are reported and skipped: the converter has nothing to bake.
#
#   tools/decode_data_check.sh [OUT_DIR]        # needs target/debug/gltf-sac (cargo build)
set -euo pipefail
cd "$(dirname "$0")/.."
DATA="${SAC_DATA:-../shared/data}"
OUT="${1:-target/decode-data}"
BIN="${GLTF_SAC:-target/debug/gltf-sac}"
if [ ! -d "$DATA" ]; then
  echo "SKIPPED: $DATA not found"
  exit 0
fi
mkdir -p "$OUT"
PAIRS=()
while IFS= read -r src; do
  b=$(basename "${src%.*}")
  if ! err=$("$BIN" "$src" "$OUT/$b.glb" 2>&1); then
    if grep -q "nothing to bake" <<<"$err"; then
      echo "skipped $src: no animation deforms a mesh"
      continue
    fi
    echo "$err"
    exit 1
  fi
  "$BIN" decode "$OUT/$b.glb" "$OUT/$b-decoded.glb"
  PAIRS+=("$src" "$OUT/$b-decoded.glb")
done < <(find "$DATA/khronos" "$DATA/threejs" \( -name '*.glb' -o -name '*.gltf' \) | sort)
mapfile -t DECODED < <(for ((i = 1; i < ${#PAIRS[@]}; i += 2)); do echo "${PAIRS[i]}"; done)
node tools/validate.mjs "${DECODED[@]}" >/dev/null
node tools/decode_check.mjs "${PAIRS[@]}"
