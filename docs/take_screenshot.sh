#!/usr/bin/env bash
# Takes docs/dashboard.png (the app under Xvfb, mid-docking on the simulated site) and
# docs/calibration.png (the technician's screen after 12 captured views and Calibrate).
# Needs (Debian): xvfb imagemagick xdotool libxcursor1 libxi6 libxkbcommon-x11-0 libegl1 libgl1-mesa-dri
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
display=:97
Xvfb "$display" -screen 0 1280x800x24 >/dev/null 2>&1 &
xvfb=$!
app=
trap 'kill $app $xvfb 2>/dev/null || true' EXIT
sleep 1
DISPLAY=$display ./target/release/atrs app --dock >/dev/null 2>&1 &
app=$!
# About 3 s into the docking the chair is half way, with its path ahead drawn.
sleep "${SHOT_DELAY_S:-3.5}"
DISPLAY=$display import -window root docs/dashboard.png
echo "wrote docs/dashboard.png"
kill $app
DISPLAY=$display ./target/release/atrs app --screen calibration >/dev/null 2>&1 &
app=$!
sleep 4
# Capture view, Move board, twelve times (the buttons' places at 1280 x 800), then Calibrate.
for _ in $(seq 1 12); do
    DISPLAY=$display xdotool mousemove 1036 162 click 1
    sleep 0.4
    DISPLAY=$display xdotool mousemove 886 162 click 1
    sleep 0.8
done
DISPLAY=$display xdotool mousemove 880 472 click 1
sleep 1.5
DISPLAY=$display import -window root docs/calibration.png
echo "wrote docs/calibration.png"
