# ruff: noqa  (a measurement script, kept as it was run; see docs/benchmarks.md, speed round 22)
# kab.py with kernel B run under numba's dynamic schedule (chunks of CH outer nodes)
# usage: CH=1 NUMBA_THREADING_LAYER=omp python docs/measure/kab_chunks.py <old numba_kernels.py> <cycle> <SOC points> [every k-th step] [rounds]
# Two sources of the level-set kernel in ONE process, on the same recorded steps, step by step in
# alternating order (so that the machine's drift falls on both alike): kernel seconds of each and
# whether their outputs are equal. A is the kernel source in the file given (an old copy of
# numba_kernels.py), B the package's own or, with KB=<file>, that file's.
# NOALIAS_B=1 (with an empty DDP_KERNEL_DIR, so that B compiles here): B's functions compiled with
# numba's `noalias` flag, which numba otherwise sets only for a parallel loop's body (NOALIAS_B=control:
# the same steps without the flag); prints how many noalias attributes B's parts' LLVM definitions carry.
# HELPERS_B=push_run,next_run (with NOALIAS_B=control and a B source that differs from A's): those
# helpers of ddp/engines/numba_helpers.py inlined by numba (inline="always") in B instead.
# VAR=<variant> (added in speed round 20): that variant's problem instead of the recommended DDP's; REC=A (also):
# the steps are recorded by a solve with A's kernel (for a B that is not exact, timed on A's steps).
# usage: [VAR=interp] [REC=A] [KB=<file>] [NOALIAS_B=1 DDP_KERNEL_DIR=<empty folder>] NUMBA_THREADING_LAYER=omp python docs/measure/kab.py <old numba_kernels.py> <cycle> <SOC points> [every k-th step] [rounds] [threads]
import ast, os, sys, time
import numpy as np
import numba
old_path, cycle, n_s = sys.argv[1], sys.argv[2], int(sys.argv[3])
every = int(sys.argv[4]) if len(sys.argv) > 4 else 6
rounds = int(sys.argv[5]) if len(sys.argv) > 5 else 3
numba.set_num_threads(int(sys.argv[6]) if len(sys.argv) > 6 else 2)
import ddp.engines.numba_engine as ne
from ddp.engines import numba_kernels
from phev_cosim.validation.validate import ValidationConfig, problem_for
from phev_cosim.dp.variants import VARIANTS
from ddp import solve


def sources(path):
    """The file's functions' sources, its PARTS (the kernels' parts compiled beside them) and its
    INLINE_PARTS (which of them LLVM inlines)."""
    text = open(path).read()
    tree = ast.parse(text).body
    out = {n.name: ast.get_source_segment(text, n) for n in tree if isinstance(n, ast.FunctionDef)}
    for n in tree:
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "INLINE_PARTS":
            out["INLINE_PARTS"] = frozenset(ast.literal_eval(n.value.args[0]))
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", "") == "PARTS":
            out["PARTS"] = ast.literal_eval(n.value)
    return out


pb = problem_for(ValidationConfig(cycle=cycle), VARIANTS[os.environ.get("VAR", "recommended")], n_s)
kernels = {}
src0 = ne._source
inline0 = numba_kernels.INLINE_PARTS
parts0 = numba_kernels.PARTS
for tag, srcs in (("A", sources(old_path)), ("B", sources(os.environ.get("KB", numba_kernels.__file__)))):
    for name, text in srcs.items():      # a part the package lacks: a stand-in (only its name is read)
        if not name.isupper() and not hasattr(numba_kernels, name):
            ns = {}
            exec(text, ns)
            setattr(numba_kernels, name, ns[name])
    # a part the file lacks (the other source's own) is compiled from the package, unused
    ne._source = lambda t, srcs=srcs: srcs.get(t.__name__) or src0(t)
    ne._compile.cache_clear()
    numba_kernels.INLINE_PARTS = srcs.get("INLINE_PARTS", inline0)
    numba_kernels.PARTS = srcs.get("PARTS", parts0)
    kernels[tag] = ne.make_level_kernel(pb.inner_numba_level)
ne._compile.cache_clear()
# the recording solve compiles B (round 20: with B's own parts, which may include one A lacks)
numba_kernels.INLINE_PARTS = srcs.get("INLINE_PARTS", inline0)
numba_kernels.PARTS = srcs.get("PARTS", parts0)
if os.environ.get("REC") == "A":      # (round 20) the recording solve runs A: for a B that is not exact
    srcA = sources(old_path)
    ne._source = lambda t: srcA.get(t.__name__) or src0(t)
    numba_kernels.INLINE_PARTS = srcA.get("INLINE_PARTS", inline0)
    numba_kernels.PARTS = srcA.get("PARTS", parts0)
if os.environ.get("NOALIAS_B"):       # B is compiled later, with the flag: the recording solve runs A
    ne._compile_in_child = lambda k, s: False
    srcA = sources(old_path)
    ne._source = lambda t: srcA.get(t.__name__) or src0(t)
    numba_kernels.INLINE_PARTS = srcA.get("INLINE_PARTS", inline0)
    numba_kernels.PARTS = srcA.get("PARTS", parts0)
rec = []
_call0 = ne._call
step = [0]
def call(kernel, args):
    _call0(kernel, args)
    if len(args) == 26:
        if step[0] % every == 0:
            rec.append(tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
        step[0] += 1
ne._call = call
solve(pb, engine="numba", store_all_c2g=True)      # kernel B (A with NOALIAS_B) records its steps' inputs
ne._call = _call0
print(f"{len(rec)} steps recorded of {step[0]}", flush=True)
outs = {t: [tuple(np.empty_like(a) for a in r[22:26]) for r in rec] for t in kernels}
if os.environ.get("NOALIAS_B"):
    from numba.core import cpu
    fin0 = cpu.CPUTargetOptions.finalize
    switch = [False]
    def fin(self, flags, options):
        fin0(self, flags, options)
        if switch[0]:
            flags.noalias = True
    cpu.CPUTargetOptions.finalize = fin
    _call0(kernels["A"], rec[0][:22] + outs["A"][0])
    switch[0] = os.environ.get("NOALIAS_B") != "control"     # "control": compiled here, without the flag
    from ddp.engines import numba_helpers
    for h in filter(None, os.environ.get("HELPERS_B", "").split(",")):
        kernels["B"].py_func.__globals__["_" + h] = numba.njit(inline="always")(getattr(numba_helpers, f"_{h}_py"))
    _call0(kernels["B"], rec[0][:22] + outs["B"][0])
    switch[0] = False
    for name, mod in list(sys.modules.items()):     # did the flag reach B's parts? noalias in their IR
        if name.startswith("_ddp_kernel_level_kernel") and mod is sys.modules.get(kernels["B"].py_func.__module__):
            for part in (srcs for srcs in sources(os.environ.get("KB", numba_kernels.__file__)).get("PARTS", parts0)["level_kernel"]):
                d = getattr(mod, part)
                for ir in d.inspect_llvm().values():
                    heads = [l for l in ir.splitlines() if l.startswith("define") and part in l]
                    print(f"B's {part}: {sum(h.count('noalias') for h in heads)} noalias in {len(heads)} definitions", flush=True)
for k in kernels.values():                          # load/compile both before timing
    _call0(k, rec[0][:22] + outs["A"][0])
for rnd in range(rounds):
    per = {t: 0.0 for t in kernels}
    for i, r in enumerate(rec):
        for t in (("A", "B") if (i + rnd) % 2 == 0 else ("B", "A")):
            t0 = time.perf_counter()
            if t == "B":
                with numba.parallel_chunksize(int(os.environ.get("CH", "1"))):
                    kernels[t](*(r[:22] + outs[t][i]))
            else:
                kernels[t](*(r[:22] + outs[t][i]))
            per[t] += time.perf_counter() - t0
    same = all(all(np.array_equal(a, b) for a, b in zip(outs["A"][i][:3], outs["B"][i][:3])) for i in range(len(rec)))
    ev = [sum(int(o[3].sum()) for o in outs[t]) for t in ("A", "B")]
    print(f"round {rnd}: A {per['A']:.3f} s  B {per['B']:.3f} s  B/A {per['B'] / per['A']:.3f}  outputs equal {same}  evals {ev[0]/1e6:.1f}M {ev[1]/1e6:.1f}M", flush=True)
