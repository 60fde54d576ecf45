#!/usr/bin/env bash
# Registers, spills and occupancy of every compute module of auvmc on real AMD instruction sets,
# measured without a GPU: writes the modules as SPIR-V (examples/shader_spirv.rs, the options
# wgpu's Vulkan backend uses) and compiles each with Mesa's RADV on an offline device through
# ../shared/tools/shader-stats. Prints one Markdown table (the one in docs/gpu.md).
#
# usage: bench/gpu/shader-stats.sh [OUT_DIR]        (FAMILIES="navi21 navi10 vega10" by default)
#   needs: apt-get install -y gcc libvulkan-dev mesa-vulkan-drivers
#   SHADER_STATS=path/to/shader-stats overrides where the tool is (default ../shared/tools/).
set -euo pipefail
cd "$(dirname "$0")/../.."
out=${1:-$(mktemp -d)}
tool=${SHADER_STATS:-../shared/tools/shader-stats}
[[ -x $tool ]] || { echo "shader-stats.sh: no $tool (set SHADER_STATS)" >&2; exit 2; }
cargo run --quiet --release --example shader_spirv -- "$out" >&2
export FAMILIES=${FAMILIES:-navi21 navi10 vega10}
echo "| family | module | entry | VGPRs | spilled VGPRs | spilled SGPRs | scratch B | waves/SIMD | instructions |"
echo "|---|---|---|---:|---:|---:|---:|---:|---:|"
python3 - "$out/modules.json" <<'PY' | while read -r file bindings entries; do
import json, sys
for m in json.load(open(sys.argv[1])):
    print(m["file"], m["bindings"], " ".join(m["entries"]))
PY
  # shellcheck disable=SC2086
  "$tool" "$out/$file" "$bindings" $entries | awk -v mod="${file%.spv}" '
    NR > 1 && NF == 8 {printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s |\n", $1, mod, $2, $3, $4, $5, $6, $7, $8}
    NR > 1 && NF != 8 {print "| " $0 " |"}'
done
