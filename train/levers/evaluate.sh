#!/usr/bin/env bash
# Export lever runs to ONNX and score them under a shipped preset's chain (CHAIN, default
# luo-onnx-sgm: the same cost, SGM and refinement, only the model differs) beside census-sgm and
# that preset, in one bench run on the development set and the rendered validation pairs.
#   [CHAIN=luo9s-onnx-sgm] train/levers/evaluate.sh OUT.json NAME=CHECKPOINT [NAME=CHECKPOINT ...]
set -euo pipefail
out=$1; shift
mkdir -p out/levers
chain=${CHAIN:-luo-onnx-sgm}
methods=census-sgm,$chain
for spec in "$@"; do
  name=${spec%%=*}; ckpt=${spec#*=}
  onnx=out/levers/$name.onnx
  [ -f "$onnx" ] || python export/export_onnx.py --checkpoint "$ckpt" --out "$onnx" > "out/levers/$name.export.log"
  sed -e "s#preset: [a-z0-9]*,#model: $onnx,#" -e "s#^description: .*#description: lever run $name under $chain#" \
    "rapnet/configs/stereo/$chain.yaml" > "out/levers/$name.yaml"
  methods=$methods,out/levers/$name.yaml
done
D=../shared/data/stereo
rapnet bench --data $D/middlebury2001 --data $D/middlebury2003_quarter --data $D/middlebury2005_third \
  --data data/render/val_bin --data data/render/val_flying --data data/render/val_rooms \
  --method "$methods" --json "$out"
