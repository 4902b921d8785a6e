#!/usr/bin/env bash
# Takes docs/dashboard.png: the app under Xvfb, mid-docking on the simulated site.
# Needs (Debian): xvfb imagemagick libxcursor1 libxi6 libxkbcommon-x11-0 libegl1 libgl1-mesa-dri
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
display=:97
Xvfb "$display" -screen 0 1280x800x24 >/dev/null 2>&1 &
xvfb=$!
trap 'kill $app $xvfb 2>/dev/null || true' EXIT
sleep 1
DISPLAY=$display ./target/release/atrs app --dock >/dev/null 2>&1 &
app=$!
# About 3 s into the docking the chair is half way, with its path ahead drawn.
sleep "${SHOT_DELAY_S:-3.5}"
DISPLAY=$display import -window root docs/dashboard.png
echo "wrote docs/dashboard.png"
