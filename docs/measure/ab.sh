# old (worktree "$OLD") and new code alternately: kernel and solve time of one variant, mesh, cycle
HERE=$(cd "$(dirname "$0")" && pwd); ROOT=$(cd "$HERE/../.." && pwd); OLD=${OLD:-/tmp/old}   # OLD: a worktree of the code to compare with
# usage: OLD=<worktree> CYC=udds THR=2 REPS=2 bash docs/measure/ab.sh recommended 221 [rounds]
for r in $(seq ${3:-2}); do
  (cd "$OLD" && DDP_KERNEL_DIR=/tmp/kd_old PYTHONPATH="$OLD" python "$HERE/kt.py" $1 $2)
  (cd "$ROOT" && python "$HERE/kt.py" $1 $2)
done 2>&1 | grep evals
