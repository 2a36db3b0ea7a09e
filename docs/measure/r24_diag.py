# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 24)
# kab.py on r24_variants.py's kB_diag.py: over the recorded steps the ordered inputs, those whose lower region the
# summary closes, those whose lower region the per-node masks close, and the summaries made again; with "tables" as
# a fifth argument kB_tblcount.py's instead: outer nodes, inputs, block table tests and table entries built (decoded
# from out_evals)
# usage: NUMBA_THREADING_LAYER=omp python docs/measure/r24_diag.py <out folder of r24_variants.py> <cycle> <SOC points> [every k-th step] [tables]
import sys, os
d, cyc, n_s = sys.argv[1], sys.argv[2], sys.argv[3]
every = sys.argv[4] if len(sys.argv) > 4 else "3"
tables = len(sys.argv) > 5 and sys.argv[5] == "tables"
sys.argv = ["kab", os.path.join(d, "kA.py"), cyc, n_s, every, "1"]
os.environ["REC"] = "A"; os.environ["KB"] = os.path.join(d, "kB_tblcount.py" if tables else "kB_diag.py")
src = open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "kab.py")).read()
if tables:
    src = src.replace('    print(f"round {rnd}', '    o3 = np.concatenate([o[3] for o in outs["B"]]); print("outer nodes", len(o3), "inputs", (o3 >> 40).sum(), "block tests", ((o3 >> 20) & (2**20 - 1)).sum(), "table builds", (o3 & (2**20 - 1)).sum())\n    print(f"round {rnd}')
else:
    src = src.replace('    print(f"round {rnd}', '    o3 = np.concatenate([o[3] for o in outs["B"]]); print("inputs", (o3 >> 30).sum(), "low_closed", (o3 & 1023).sum(), "mask-closed", ((o3 >> 10) & 1023).sum(), "dirty", ((o3 >> 20) & 1023).sum())\n    print(f"round {rnd}')
exec(compile(src, "kab", "exec"))
