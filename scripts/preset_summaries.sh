#!/usr/bin/env bash
# Write the summary of every preset run (and of the schedule, speed and config runs) to OUTDIR,
# with the wall-clock fields removed, so that two builds can be compared bit for bit:
#
#   scripts/preset_summaries.sh /tmp/before   # on the old build
#   scripts/preset_summaries.sh /tmp/after    # on the new build
#   diff -r /tmp/before /tmp/after            # a refactor must print nothing
#
# Numbers are printed by serde_json in Rust's shortest round-trip form: equal text means
# bitwise-equal numbers. QUADCPG names the binary (default: target's release build).
set -euo pipefail
out=${1:?usage: scripts/preset_summaries.sh OUTDIR}
bin=${QUADCPG:-${CARGO_TARGET_DIR:-target}/release/quadcpg}
mkdir -p "$out"
strip='del(.wall_s, .realtime_factor)'
# Fields added after the first comparison (the summary's robot and segment fields) are left out with STRIP_NEW=1.
[ "${STRIP_NEW:-0}" = 1 ] && strip='del(.wall_s, .realtime_factor, .final_gait, .footfall_error_cycles, .segments, .duration_s, .robot, .torque_limited_ticks, .torque_limited_fraction)'
run() { # name, flags...
  local name=$1; shift
  "$bin" run --quiet --no-record --seed 1 --summary-json "$out/$name.raw.json" --force "$@" || echo "exit $? for $name" >"$out/$name.exit"
  if [ -f "$out/$name.raw.json" ]; then jq -S "$strip" "$out/$name.raw.json" >"$out/$name.json"; rm "$out/$name.raw.json"; fi
}
for g in walk walk-diagonal trot pace bound gallop-transverse gallop-rotary pronk paper; do
  run "$g" --gait "$g" --duration 20
done
run trot-omega18 --gait trot --omega1 18 --duration 10
run trot-speed --gait trot --speed 0.6 --duration 20
run walk-to-trot --gait walk --omega1-ramp 11:15.7 --transition trot@13.5 --duration 30
run trot-substeps --gait trot --timestep 0.001 --substeps 2 --duration 5
run trot-cmd --gait trot --cmd 0.5,0.1,0.4 --duration 10
run walk-cmd-schedule --gait walk --cmd-schedule examples/commands/tour.csv --duration 20
run trot-speed-ramp --gait trot --speed-ramp 0.4:1.2 --duration 20
run auto-gait --speed-ramp 0.2:1.6 --auto-gait --map tests/data/map-builtin.json --duration 30
run walk-stairs --gait walk --terrain stairs:0.05:0.3 --duration 10
run trot-push-payload --gait trot --push 2:0.5 --payload 4 --friction 0.6 --duration 10
run pace-omega --gait pace --omega1 20 --duration 10
cfg=$(mktemp --suffix .toml)
printf '[gait]\nkp = 150.0\nstep_length = 0.12\n[cpg]\nmu = 8.0\n[sim]\nseed = 3\n' >"$cfg"
"$bin" run --quiet --no-record --config "$cfg" --duration 10 --summary-json "$out/config.raw.json" --force
jq -S "$strip" "$out/config.raw.json" >"$out/config.json"; rm "$out/config.raw.json" "$cfg"
"$bin" sweep --gait trot,walk --omega1 9:19:2.5 --duration 5 --jobs 2 --quiet --csv "$out/sweep.csv" --force
"$bin" tune --gait trot --speed 1.1 --duration 12 --points 9 --json >"$out/tune.json" 2>"$out/tune.err" || echo "exit $?" >>"$out/tune.err"
for g in walk walk-diagonal trot pace bound gallop-transverse gallop-rotary pronk paper; do
  "$bin" design --gait "$g" --json >"$out/design-$g.json" 2>&1 || echo "exit $?" >>"$out/design-$g.json"
done
"$bin" design --target pi,pi/2,pi --json >"$out/design-custom.json"
"$bin" map --gaits walk,trot --speeds 0.3:0.9:0.3 --duration 6 --scan-points 4 --jobs 2 --json 2>"$out/map.err" | jq -S "del(.wall_s)" >"$out/map.json" || echo "exit $?" >>"$out/map.err"
"$bin" robustness --gait trot,walk --condition flat --condition slope:5 --condition cmd:0.3,0,0.5 --seeds 1-2 --duration 5 --jobs 2 --csv "$out/robustness.csv" --force 2>&1 | sed -E "s/ in [0-9.]+ s\$//" >"$out/robustness.txt" || echo "exit $?" >>"$out/robustness.txt"
echo '{"gait":"bound","duration":5,"seed":2,"push":{"period_s":1,"dv_mps":0.3,"duration_s":0.1}}' | "$bin" eval --spec - | jq -S "$strip" >"$out/eval.json"
echo "wrote $(ls "$out" | wc -l) files to $out"
