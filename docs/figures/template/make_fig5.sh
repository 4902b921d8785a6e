#!/usr/bin/env bash
# Makes docs/figures/template/template_margin.png (the paper's Fig. 5 for our templates) and
# margins.jsonl: a composite template built from rendered frames at 5-95 kLux through three
# ordinary cameras (linear, sRGB, gamma 0.6; 0-1 px of defocus), then both templates measured on
# other frames (other poses and seeds). Run from the repository's root; takes about a minute.
set -euo pipefail
cd "$(dirname "$0")/../../.."
cargo build --release
atrs=./target/release/atrs
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/calib" "$work/train" "$work/held"
cp calib/camera.json calib/site.json "$work/calib/"
responses=(linear srgb gamma:0.6)
defocus=(0 0.5 1.0)
render() { # dir k lux
    local k=$2 lux=$3
    local x y t
    x=$(python3 -c "import math; print(-1.8 + 0.3*math.sin($k*1.3))")
    y=$(python3 -c "import math; print(0.3*math.cos($k*0.7))")
    t=$(python3 -c "import math; print(0.3*math.sin($k*0.9))")
    "$atrs" render --calib "$work/calib" --pose="$x,$y,$t" --lux "$lux" --seed $((100 + k)) \
        --response "${responses[$((k % 3))]}" --defocus "${defocus[$((k % 3))]}" \
        --out "$1/frame_${lux}klux_$k.png"
}
lights=(5 10 20 40 70 95)
for i in "${!lights[@]}"; do
    for k in 0 1 2 3; do render "$work/train" $((10 * i + k)) "${lights[$i]}"; done
    for k in 0 1 2; do render "$work/held" $((1000 + 10 * i + k)) "${lights[$i]}"; done
done
"$atrs" template build --calib "$work/calib" "$work"/train/*.png
"$atrs" template evaluate --calib "$work/calib" --plot docs/figures/template "$work"/held/*.png \
    > docs/figures/template/margins.jsonl
echo "wrote docs/figures/template/template_margin.png and margins.jsonl"
