#!/usr/bin/env bash
# Takes docs/dashboard.png (the app under Xvfb, mid-docking on the simulated site) and
# docs/calibration.png (the technician's screen after 12 captured views and Calibrate) and
# docs/calibration_pose.png (its camera-pose step after marking 8 landmarks and Solve) and
# docs/drift_refused.png (the simulated camera bumped by 1 degree, then Dock pressed). The app
# runs on a scratch copy of calib/, so that nothing it saves lands in the repository.
# Needs (Debian): xvfb imagemagick xdotool libxcursor1 libxi6 libxkbcommon-x11-0 libegl1 libgl1-mesa-dri
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release
display=:97
calib=$(mktemp -d)
cp calib/*.json calib/*.png "$calib/"
Xvfb "$display" -screen 0 1280x800x24 >/dev/null 2>&1 &
xvfb=$!
app=
trap 'kill $app $xvfb 2>/dev/null || true; rm -rf "$calib"' EXIT
# Ends the running app (if any) and starts `atrs app` with these flags on the scratch calibration.
restart_app() {
    if [ -n "$app" ]; then kill "$app"; fi
    DISPLAY=$display ./target/release/atrs app --calib "$calib" "$@" >/dev/null 2>&1 &
    app=$!
}
sleep 1
restart_app --dock
# About 3 s into the docking the chair is half way, with its path ahead drawn.
sleep "${SHOT_DELAY_S:-3.5}"
DISPLAY=$display import -window root docs/dashboard.png
echo "wrote docs/dashboard.png"
restart_app --screen calibration
sleep 4
# Capture view, Move board, twelve times (the buttons' places at 1280 x 800), then Calibrate.
for _ in $(seq 1 12); do
    DISPLAY=$display xdotool mousemove 1036 237 click 1
    sleep 0.4
    DISPLAY=$display xdotool mousemove 886 237 click 1
    sleep 0.8
done
DISPLAY=$display xdotool mousemove 880 547 click 1
sleep 1.5
DISPLAY=$display import -window root docs/calibration.png
echo "wrote docs/calibration.png"
restart_app --screen calibration
sleep 4
# The camera-pose step: each landmark of calib/site.json tapped where the nominal camera sees
# it (the frame shown at 0.7754 screen points a pixel from (8, 61)), then named; Solve.
DISPLAY=$display xdotool mousemove 1007 80 click 1
sleep 1
landmarks="628.7,556.1,251 394.2,556.2,309 610.8,556.8,367 412.1,556.8,425 832.8,417.8,483 190.2,417.8,541 755.4,289.6,599 267.6,289.6,657"
for landmark in $landmarks; do
    IFS=, read -r u v button_y <<<"$landmark"
    x=$(python3 -c "print(round(8 + ($u + 0.5) * 0.7754))")
    y=$(python3 -c "print(round(61 + ($v + 0.5) * 0.7754))")
    DISPLAY=$display xdotool mousemove "$x" "$y" click 1
    sleep 0.5
    DISPLAY=$display xdotool mousemove 900 "$button_y" click 1
    sleep 0.5
done
DISPLAY=$display xdotool mousemove 1000 500
for _ in 1 2 3 4 5 6; do DISPLAY=$display xdotool click 5; sleep 0.1; done
sleep 0.5
DISPLAY=$display xdotool mousemove 880 243 click 1
sleep 1
DISPLAY=$display xdotool mousemove 1000 500
for _ in 1 2 3; do DISPLAY=$display xdotool click 5; sleep 0.1; done
sleep 0.5
DISPLAY=$display import -window root docs/calibration_pose.png
echo "wrote docs/calibration_pose.png"
restart_app
sleep 4
# Scroll the controls to the simulation's Bump camera (1 degree), back up, and press Dock.
DISPLAY=$display xdotool mousemove 1000 500
for _ in $(seq 1 10); do DISPLAY=$display xdotool click 5; sleep 0.1; done
sleep 0.5
DISPLAY=$display xdotool mousemove 950 666 click 1
sleep 1.5
DISPLAY=$display xdotool mousemove 1000 300
for _ in $(seq 1 10); do DISPLAY=$display xdotool click 4; sleep 0.1; done
DISPLAY=$display xdotool mousemove 1055 129 click 1
sleep 1.5
DISPLAY=$display import -window root docs/drift_refused.png
echo "wrote docs/drift_refused.png"
