#!/usr/bin/env bash
# The same sweep on one or more machines with GNU parallel: N shards, each its own JSON-lines
# file (resumable with --resume), then merged into the single-machine CSV.
#   scripts/parallel_sweep.sh 8                    # 8 shards on this machine, 1 core each
#   parallel -S host1,host2 ...                    # the same line spreads them over ssh hosts
set -euo pipefail
N=${1:-8}
QUADCPG=${QUADCPG:-quadcpg}
seq 0 $((N - 1)) | parallel -j "$N" "$QUADCPG" sweep --gait walk,trot,pace,bound --omega1 8:40:0.05 --duration 20 -q \
  --jobs 1 --shard {}/"$N" --jsonl sweep-part-{}.jsonl --resume
"$QUADCPG" merge sweep-part-*.jsonl --csv sweep.csv --force
