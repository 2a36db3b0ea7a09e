# a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21
# usage: bash docs/measure/val_ab2.sh <commit A> <commit B> [pairs]
# the README's validate in fresh clones of two commits, alternately (each after `sleep 8`): wall, peak RSS, timing
cd "$(git rev-parse --show-toplevel)"
for r in $(seq "${3:-2}"); do
  for rev in "$1" "$2"; do
    sleep 8
    d=$(mktemp -d); git clone -q . "$d/p"; (cd "$d/p" && git checkout -q "$rev" && /usr/bin/time -f "$rev wall %e s, maxrss %M kB" bash -c "pip install -q -e . 2>/dev/null && python -m phev_cosim validate --no-progress > /dev/null" 2>&1 | tail -1; python -c "
import json;d=json.load(open('build/validation/results.json'));t=d['timing'];print('  stage', round(t['wall_s'],1), 'solves', round(t['solves_s'],1), 'replays', round(t['replays_s'],1))")
    rm -rf "$d"
  done
done
