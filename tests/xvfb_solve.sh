#!/usr/bin/env bash
# Runs the real app window under Xvfb, clicks Run with xdotool, waits for the solve
# and saves a screenshot: `tests/xvfb_solve.sh [OUT.png]` (default target/xvfb/solve.png).
# Needs xvfb, xdotool, imagemagick and a Vulkan driver (mesa-vulkan-drivers).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-target/xvfb/solve.png}"
mkdir -p "$(dirname "$out")"
bin=target/release/motion-analogies
[ -x "$bin" ] || cargo build --release
display=:$((90 + RANDOM % 9))
Xvfb "$display" -screen 0 1400x900x24 >/dev/null 2>&1 &
xvfb=$!
state=$(mktemp -d)
trap 'kill $app $xvfb 2>/dev/null || true; rm -rf "$state"' EXIT
sleep 1
export DISPLAY=$display MOTION_ANALOGIES_STATE_DIR=$state
"$bin" app --demo dog-sneaky --no-autosave >"$state/app.log" 2>&1 &
app=$!
win=""
for _ in $(seq 60); do
  win=$(xdotool search --name "Motion Analogies" 2>/dev/null | head -1 || true)
  [ -n "$win" ] && break
  sleep 0.5
done
[ -n "$win" ] || { echo "no window"; cat "$state/app.log"; exit 1; }
xdotool windowmove "$win" 0 0
sleep 4 # the demo case loads and is analysed
# Run is the first button of the toolbar under the menu bar: the same place whatever
# the panel layout (the panels dock and move; the toolbar does not).
xdotool mousemove --window "$win" 26 36 click 1
for _ in $(seq 120); do
  grep -q "solver: started" "$state/app.log" && break
  sleep 0.25
done
grep -q "solver: started" "$state/app.log" || { echo "the click did not start a solve"; cat "$state/app.log"; exit 1; }
sleep 6 # dog-sneaky takes about 2 s to converge; then playback runs
import -window root "$out"
echo "screenshot: $out"
