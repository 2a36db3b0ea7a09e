"""The policy FMU's data: what the closed-loop decision reads, stored compactly in one file.

A nearest-node DDP needs the policy table and the feasibility bits of every step; an
interpolating one the cost-to-go J (float32) and the level L (16-bit codes, :mod:`ddp.steps`)
of every step and no policy table. Each array is stored byte-plane shuffled (the k-th byte of
every value together, which makes the slowly varying high bytes of floats compress) and
LZMA-compressed in a ZIP file; the problem's description (variant switches, mesh, cycle, start
values) is a JSON entry. Reading needs NumPy and the standard library only.
"""
from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

from ddp import Solution, StepStore

from ..dp.problem import MeshSpec, PHEVProblem
from ..dp.variants import Variant
from ..model.cycles import DriveCycle

FORMAT = "phev-policy-1"


def _shuffle(a: np.ndarray) -> bytes:
    b = np.ascontiguousarray(a).view(np.uint8).reshape(-1, a.dtype.itemsize)
    return np.ascontiguousarray(b.T).tobytes()


def _unshuffle(data: bytes, dtype: str, shape: list[int]) -> np.ndarray:
    dt = np.dtype(dtype)
    planes = np.frombuffer(data, np.uint8).reshape(dt.itemsize, -1)
    return np.ascontiguousarray(planes.T).view(dt).reshape(shape)


def solution_arrays(problem: PHEVProblem, sol: Solution) -> dict[str, np.ndarray]:
    """The arrays of ``sol`` that the decision reads (module docstring)."""
    if problem.level_set:
        if sol.c2g is None or sol.level is None:
            raise ValueError("policy data: an interpolating solution needs J and L of every step (store_all_c2g=True)")
        out = {}
        for name, store in (("c2g", sol.c2g), ("level", sol.level)):
            out.update({k: np.asarray(v) for k, v in store.arrays(name).items()})
        return out
    if sol.feasible is None:
        raise ValueError("policy data: a nearest-node solution needs its per-step feasibility (store_feasible=True)")
    return {"policy": sol.policy, "feasible": sol.feasible}


def write_policy_data(path: str | Path, problem: PHEVProblem, sol: Solution, variant: Variant, info: dict) -> Path:
    """Write the data of ``problem``'s solution ``sol`` (``info``: start values and identity, JSON)."""
    meta = {"format": FORMAT, "variant": variant.to_dict(), "cycle": {"name": problem.cycle.name, "dt": problem.dt,
            "source": problem.cycle.source}, "mesh": vars(problem.mesh), "shape": [sol.n1, sol.n2],
            "n_steps": sol.n_steps, "info": info, "arrays": {}}
    arrays = {"speed": problem.cycle.speed, **solution_arrays(problem, sol)}
    if problem.cycle.grade is not None:
        arrays["grade"] = problem.cycle.grade
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_LZMA) as z:
        for name, a in arrays.items():
            a = np.asarray(a)
            meta["arrays"][name] = {"dtype": a.dtype.str, "shape": list(a.shape)}
            z.writestr(zipfile.ZipInfo(f"{name}.bin", date_time=(2020, 1, 1, 0, 0, 0)), _shuffle(a),
                       compress_type=zipfile.ZIP_LZMA)
        z.writestr(zipfile.ZipInfo("meta.json", date_time=(2020, 1, 1, 0, 0, 0)), json.dumps(meta, sort_keys=True),
                   compress_type=zipfile.ZIP_DEFLATED)
    path = Path(path)
    path.write_bytes(buf.getvalue())
    return path


def read_policy_data(path: str | Path, params) -> tuple[PHEVProblem, Solution, Variant, dict]:
    """The problem, the (partial) solution, the variant and ``info`` written by :func:`write_policy_data`."""
    with zipfile.ZipFile(path) as z:
        meta = json.loads(z.read("meta.json"))
        if meta.get("format") != FORMAT:
            raise ValueError(f"{path}: not policy data of format {FORMAT}")
        arr = {n: _unshuffle(z.read(f"{n}.bin"), d["dtype"], d["shape"]) for n, d in meta["arrays"].items()}
    v = Variant(**meta["variant"])
    c = meta["cycle"]
    cycle = DriveCycle(c["name"], arr["speed"], float(c["dt"]), c["source"], arr.get("grade"))
    problem = v.problem(params, cycle, MeshSpec(**meta["mesh"]))
    n1, n2 = meta["shape"]
    n = int(meta["n_steps"])
    if problem.level_set:
        stores = {name: StepStore.from_arrays(arr, name, n1, n2) for name in ("c2g", "level")}
        # no policy table: an interpolating DDP re-chooses every input (the table has no columns)
        sol = Solution(np.zeros((n, 0), np.uint8), np.zeros(0), n1, n2, c2g=stores["c2g"], level=stores["level"])
    else:
        sol = Solution(arr["policy"], np.zeros(0), n1, n2, feasible=arr["feasible"])
    return problem, sol, v, meta["info"]
