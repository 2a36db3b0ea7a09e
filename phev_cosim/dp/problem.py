"""The PHEV as a ``ddp`` problem: meshes, inputs and the SOC-free split (formulation §7; A.1-A.4, A.9).

Outer state: engine speed (node 0 = off). Inner state: SOC. Input 0 = engine off; input
``j = 1..n_T`` = engine on at ``T_e = trq_vec[j-1]``. The mechanical part of a step depends on
``(omega_ce, input, k)`` only (:func:`powertrain.ddp_mechanical_step`); the pack update runs per
SOC node (:func:`inner_numpy` and its numba twin in :mod:`phev_cosim.dp.pack_kernels`).
"""
from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ddp import Grid, Stage, buffered_linspace
from ddp.interp import inner_weights

from ..errors import InputError
from ..model.battery import pack_current, pack_maps
from ..model.cycles import DriveCycle
from ..model.pair import pair_model
from ..model.params import Params
from ..model.powertrain import OFF2OFF, OFF2ON, ON2OFF, ON2ON, MechanicalStep, ModelOptions, ddp_mechanical_step
from ..sources import solution_source_hash
from .chunk_buffers import ChunkBuffers, chunk_array
from .variants import THESIS, Variant
from .variants import variant as as_variant

LBFT = 1.356            # N*m per lb-ft (A.2)
INFEASIBLE_COST = 1e6   # gal (A.1, A.5-A.8)
NO_SOLUTION = 1000.0    # gal: a total above this means no feasible path (A.1, B.1)
STAGE_CHUNK = 64             # time steps of the mechanical model evaluated at once
ROW_CACHE = 8192             # single-state rows kept (about 30 kB each)
RISE_CHUNK_BYTES = 16 << 20  # a stage chunk's rise bounds computed in one call up to this size
#: gal per J of wheel energy not delivered (trace miss, formulation §6): 0.1 gal per kJ, some
#: 3700 times the fuel that a kJ at the wheels could save, so that the DDP first misses as little
#: wheel energy as it can and only then minimises fuel
TRACE_MISS_COST = 1e-4


class MeshError(InputError):
    """A mesh size the mesh rules cannot build."""


@dataclass(frozen=True)
class MeshSpec:
    """Mesh sizes (thesis Table 4.5; A.3): engine speed, SOC and engine torque points."""

    n_w: int = 50
    n_s: int = 1621
    n_T: int = 50
    buffer_w: int = 3
    buffer_s: int = 10
    T_max_mesh: float = 78 * LBFT

    def __post_init__(self) -> None:
        self.check_counts(self.n_s, self.n_w, self.n_T, self.buffer_s, self.buffer_w)

    @staticmethod
    def check_counts(n_s: int, n_w: int = 50, n_T: int = 50, buffer_s: int = 10, buffer_w: int = 3) -> None:
        """Refuse mesh sizes the mesh rules cannot build (A.3: ``buffer`` extra nodes beyond each
        limit, the limits themselves nodes); the message names the option a user sets."""
        if not (isinstance(n_s, (int, np.integer)) and n_s >= 2 * buffer_s + 2):
            raise MeshError(f"--soc-points {n_s}: expected at least {2 * buffer_s + 2} SOC points (the mesh "
                            f"keeps {buffer_s} points beyond each SOC limit, and both limits as points)")
        if not (isinstance(n_w, (int, np.integer)) and n_w >= 2 * buffer_w + 3):
            raise MeshError(f"--omega-points {n_w}: expected at least {2 * buffer_w + 3} engine-speed points "
                            f"('off', {buffer_w} beyond each speed limit, and both limits as points)")
        if not (isinstance(n_T, (int, np.integer)) and 1 <= n_T <= 254):
            raise MeshError(f"--torque-points {n_T}: expected 1 to 254 engine-torque points")


def omega_mesh(p: Params, m: MeshSpec) -> Grid:
    """0 (off), then ``n_w - 1`` points with the 1000/4000 rpm limits as nodes (A.3)."""
    on = buffered_linspace(p.engine.omega_min, p.engine.omega_max, m.n_w - 1, m.buffer_w)
    return Grid.from_values(np.concatenate([[0.0], on]), exact=(0.0, p.engine.omega_min, p.engine.omega_max))


def soc_mesh(p: Params, m: MeshSpec) -> Grid:
    """``linspace(0.3 - 10 d, 0.8 + 10 d, n_s)`` with 0.3 and 0.8 exact nodes (A.3)."""
    v = buffered_linspace(p.battery.SOC_min, p.battery.SOC_max, m.n_s, m.buffer_s)
    return Grid.from_values(v, exact=(p.battery.SOC_min, p.battery.SOC_max))


def torque_mesh(m: MeshSpec) -> np.ndarray:
    """``linspace(0, 78 lb-ft, n_T)`` (A.2-A.3)."""
    return np.linspace(0.0, m.T_max_mesh, m.n_T)


def input_cases(n_w: int, n_T: int, speed_steps: int = 0) -> tuple[np.ndarray, ...]:
    """Per (engine-speed node, input): case, torque index (-1: none), valid, and the step to the
    next engine-speed node of a steered ON2ON (0 otherwise).

    Thesis formulation (``speed_steps = 0``, A.1): input 0 = off, ``j = 1..n_T`` = on at torque
    ``j - 1``. Steered (``speed_steps = D > 0``, formulation §7 "Steered engine speed"): from a
    running node ``i``, input 0 = stop, input ``1 + t (2D + 1) + (d + D)`` = on at torque ``t``,
    next node ``i + d`` for ``d = -D..D`` (valid while that node is a running one). From "off"
    only "stay off" and "start" are evaluated, in both.
    """
    n_d = 2 * speed_steps + 1
    nu = 1 + n_T * n_d
    j = np.arange(nu)[None, :]
    off = (np.arange(n_w) == 0)[:, None]
    case = np.where(off, np.where(j == 0, OFF2OFF, OFF2ON), np.where(j == 0, ON2OFF, ON2ON))
    dnode = np.where(off | (j == 0), 0, (j - 1) % n_d - speed_steps)
    nxt = np.arange(n_w)[:, None] + dnode
    valid = np.where(off, j <= 1, (j == 0) | ((nxt >= 1) & (nxt <= n_w - 1)))
    tidx = np.where(off | (j == 0), -1, (j - 1) // n_d)
    return case, np.broadcast_to(tidx, case.shape), valid, np.broadcast_to(dnode, case.shape)


# --- the pack part, twice: arrays (numpy engine, rollout) and scalars (numba kernel) ---------
# tab columns per SOC node: V_oc, R_dis, R_ch, dt/Q_pack, SOC_min, SOC_max; aux: P_batt, drop.

def pack_tables(params: Params, soc_grid: Grid, dt: float) -> np.ndarray:
    """The per-SOC-node table the pack part reads (columns as the comment above)."""
    b = params.battery
    s = soc_grid.values
    voc, rdis, rch = pack_maps(b, s)
    n = len(s)
    return np.column_stack([voc, rdis, rch, np.full(n, dt / b.Q_pack), np.full(n, b.SOC_min), np.full(n, b.SOC_max)])


def _pack_next(aux, soc, tab):
    """SOC_next and deliverability over arrays, and the SOC limits (columns as above)."""
    P = aux[..., 0]
    drop = aux[..., 1]
    voc, rdis, rch, dtq, lo, hi = (tab[..., i] for i in range(6))
    r = np.where(P > 0, rdis, rch)
    deliv = voc * voc - 4.0 * r * P >= 0
    with np.errstate(invalid="ignore"):
        cur = pack_current(voc, r, np.where(deliv, P, 0.0))
    nxt = np.where(deliv, soc - cur * dtq, soc)
    nxt = np.where(drop > 0, np.minimum(nxt, soc - drop), nxt)
    return nxt, deliv, lo, hi


def rise_band_extremes(tab, band: int) -> tuple[np.ndarray, ...]:
    """Per band of ``band`` SOC nodes: the greatest and least ``V_oc``, the least ``R_dis`` and
    ``R_ch`` (the corners :func:`pack_rise_max` reads)."""
    n = tab.shape[0]
    starts = np.arange(0, n, band)
    return (np.maximum.reduceat(tab[:, 0], starts), np.minimum.reduceat(tab[:, 0], starts),
            np.minimum.reduceat(tab[:, 1], starts), np.minimum.reduceat(tab[:, 2], starts))


def rise_band_for(n_soc: int) -> int:
    """The rise bound's band for ``n_soc`` SOC nodes: the least multiple of 128 nodes that makes at
    most four bands (128 up to 512 nodes, 256 up to 1024, 512 at 1621).

    A narrower band bounds each node's rise more tightly, so the level-set kernel evaluates fewer
    pairs, but every band is one more piece of each input's pass and one more bound per (engine-speed
    node, input) and step. On WLTC 3b the recommended DDP's kernel took 0.75-0.95x the time with
    bands of 512 nodes against 128 at 1621 points, though it evaluated 18% more pairs, and 0.90-0.96x
    with bands of 384 at 1221; two bands or one were slower again (docs/benchmarks.md, speed round 26).
    """
    return 128 * max(1, -(-int(n_soc) // 512))


def pack_rise_max(aux, tab, band: int | None = None) -> np.ndarray:
    """An upper bound of ``SOC_next - SOC`` over every SOC node where the power is deliverable,
    per (engine-speed node, input) (the stage's ``rise2``, which lets the level-set kernel bound
    a node's cost-to-go by the part of the next row it can reach); with ``band``, one per band of
    ``band`` SOC nodes (a last axis of ``ceil(n_SOC / band)``), over that band's nodes only.

    For a given power the pack current is falling in ``V_oc`` for a discharge and rising for a
    charge, and rising in ``R`` for both (formulation §5), so its least value over the SOC nodes
    is at a corner of the box of their ``V_oc`` and ``R``: the greatest ``V_oc`` (a discharge) or
    the least (a charge), with the least ``R``. A corner that cannot deliver the power means no
    node can, and no node counts. A forced start drop caps the rise at ``-drop``. The bound is
    widened by far more than the pack arithmetic's rounding.
    """
    P, drop = aux[..., 0], aux[..., 1]
    dtq = float(tab[0, 3])
    vmax, vmin, rdis, rch = rise_band_extremes(tab, tab.shape[0] if band is None else band)
    P, drop = P[..., None], drop[..., None]
    dis = P > 0
    with np.errstate(invalid="ignore"):
        i_lo = pack_current(np.where(dis, vmax, vmin), np.where(dis, rdis, rch), P)
    rise = -np.where(np.isnan(i_lo), 0.0, i_lo) * dtq
    rise = np.where(drop > 0, np.minimum(rise, -drop), rise)
    rise = rise + (1e-12 + 1e-9 * np.abs(rise))
    return rise[..., 0] if band is None else rise


def inner_numpy(aux, soc, tab):
    """SOC_next and pack feasibility for arrays (same arithmetic as the numba ``pack_row``)."""
    nxt, deliv, lo, hi = _pack_next(aux, soc, tab)
    return nxt, deliv & (soc >= lo) & (soc <= hi) & (nxt >= lo) & (nxt <= hi)


def inner_numpy_level(aux, soc, tab):
    """SOC_next, deliverability and the SOC-limit violation ``g`` (<= 0: inside) for the
    level-set rule of :mod:`ddp.interp` (same arithmetic as the numba ``pack_level``)."""
    nxt, deliv, lo, hi = _pack_next(aux, soc, tab)
    return nxt, deliv, np.maximum(np.maximum(lo - soc, soc - hi), np.maximum(lo - nxt, nxt - hi))


class PHEVProblem:
    """The thesis's DDP problem on one drive cycle (formulation §7).

    Parameters
    ----------
    params : the vehicle
    cycle : the speed trace (its ``dt`` is the DDP step)
    mesh : mesh sizes (default: Table 4.5 with 1621 SOC points)
    variant : the formulation (a :class:`~phev_cosim.dp.variants.Variant` or its name; default the
        thesis's DDP): it alone sets the model switches (:meth:`Variant.options`), how the
        cost-to-go is read at a next state (``interpolation``: ``"nearest"`` node, the thesis, A.9;
        ``"soc"`` feasibility-safe linear in SOC; ``"soc+omega"`` linear in both, between
        running-engine nodes only), the steered engine speed (``speed_steps``) and trace miss.
        Derived variants: ``THESIS.with_switches(lookup="linear")``.
    """

    infeasible_cost = INFEASIBLE_COST
    #: the level-set stages' rise bound: one per band of this many SOC nodes, best a multiple of
    #: the kernel's blocks (32, 64 or 128 nodes); None: one bound over all SOC nodes (set it
    #: before the first stage). A new problem takes ``rise_band_for(n_soc)`` of its own mesh.
    rise_band: int | None

    def __init__(self, params: Params, cycle: DriveCycle, mesh: MeshSpec = MeshSpec(),
                 variant: Variant | str = THESIS):
        if isinstance(variant, ModelOptions):
            raise TypeError("PHEVProblem: the fourth argument is the formulation, a Variant (e.g. "
                            "THESIS.with_switches(lookup='linear')), not ModelOptions: a variant's model "
                            "options are derived from it (Variant.options())")
        variant = as_variant(variant)
        speed_steps = variant.speed_steps
        if not (isinstance(speed_steps, (int, np.integer)) and 0 <= speed_steps <= mesh.n_w - 2):
            raise InputError(f"speed_steps {speed_steps!r}: expected 0 (the thesis's ON2ON) to {mesh.n_w - 2} "
                             f"engine-speed nodes per step")
        if speed_steps and variant.interpolation == "soc+omega":
            raise InputError("interpolation 'soc+omega' with a steered engine speed: a steered step lands on an "
                             "engine-speed node, so there is nothing to interpolate in engine speed; use 'soc'")
        self.variant = variant
        self.params = params
        self.cycle = cycle
        self.mesh = mesh
        self.options = variant.options()
        self.outer_grid = omega_mesh(params, mesh)
        self.inner_grid = soc_mesh(params, mesh)
        self.trq_vec = torque_mesh(mesh)
        self.n_steps = cycle.n_samples - 1
        self.dt = cycle.dt
        self.d_soc = float(self.inner_grid.dx)
        self.rise_band = rise_band_for(len(self.inner_grid))
        #: per (engine-speed node, input): the case (OFF2OFF..ON2ON), the engine torque, and
        #: whether the pair is evaluated at all (A.1: from "off" only inputs 0 and 1); a steered
        #: input's next node is in ``steer_target``
        self.input_case, tidx, self.input_valid, dnode = input_cases(mesh.n_w, mesh.n_T, self.speed_steps)
        self.n_inputs = self.input_case.shape[1]
        self.input_torque = np.where(tidx >= 0, self.trq_vec[np.maximum(tidx, 0)], 0.0)
        self._dnode = np.asarray(dnode[1])     # node step per input (the same from every running node)
        self._omega = np.broadcast_to(self.outer_grid.values[:, None], self.input_case.shape)
        self._accel = cycle.accel
        # rad per step, or None on a flat road (formulation §3): a grade of 0 is the flat road
        self._grade = cycle.grade if cycle.grade is not None and np.any(cycle.grade) else None
        self._chunk = None
        self._rows: OrderedDict = OrderedDict()     # mechanical_row's recent rows

    @property
    def interpolation(self) -> str:
        """How the cost-to-go is read at a next state (the variant's)."""
        return self.variant.interpolation

    @property
    def speed_steps(self) -> int:
        """0: the thesis's drifting engine speed; ``D > 0``: steered by up to D nodes (the variant's)."""
        return int(self.variant.speed_steps)

    @property
    def trace_miss(self) -> bool:
        """Trace miss allowed where the powertrain cannot deliver (the variant's)."""
        return bool(self.variant.trace_miss)

    def step_cost(self, fuel_g, miss_J):
        """A step's cost (gal): its fuel, plus the trace-miss charge on wheel energy not delivered."""
        return fuel_g * self.params.grams_to_gallons + TRACE_MISS_COST * miss_J

    def steer_target(self, i_w, u) -> np.ndarray:
        """Engine speed a steered ON2ON input ``u`` from node ``i_w`` goes to (rad/s; 0 where the
        input is not a steered ON2ON)."""
        vals = self.outer_grid.values
        nxt = np.clip(np.asarray(i_w) + self._dnode[np.asarray(u)], 0, len(vals) - 1)
        return np.where(self.input_case[np.asarray(i_w), np.asarray(u)] == ON2ON, vals[nxt], 0.0)

    # -- ddp.SeparableProblem --------------------------------------------------------------
    inner_numpy = staticmethod(inner_numpy)

    @property
    def level_set(self) -> bool:
        """The solver reads the cost-to-go by ddp.interp's level-set rule (not the nearest node)."""
        return self.interpolation != "nearest"

    def outer_next(self, omega_next, case) -> tuple[np.ndarray, np.ndarray | None]:
        """Next engine-speed node(s): the nearest node, or with ``soc+omega`` the lower running
        node and the weight of the one above (a stop or an engine that stays off: node 0)."""
        if self.interpolation != "soc+omega":
            if self._compiled_model is not None:      # numba: the compiled twin of Grid.snap
                from .stage_kernels import snap_many, snap_row
                g, x = self.outer_grid, np.ascontiguousarray(omega_next, dtype=float)
                out = np.empty(x.shape, np.int64)
                snap = snap_many if x.size > 4096 else snap_row
                snap(g.values, g.uniform, g.x0, g.dx if g.dx else 1.0, x.reshape(-1), out.reshape(-1))
                return out, None
            return self.outer_grid.snap(omega_next), None
        on_grid = self.running_grid
        lo, t = inner_weights(on_grid, omega_next)
        running = (np.asarray(case) == ON2ON) | (np.asarray(case) == OFF2ON)
        return np.where(running, lo + 1, 0), np.where(running, t, 0.0)

    @cached_property
    def running_grid(self) -> Grid:
        """The engine-speed nodes of a running engine (all but "off")."""
        return Grid.from_values(self.outer_grid.values[1:])

    inner_numpy_level = staticmethod(inner_numpy_level)

    @property
    def inner_numba(self):
        from .pack_kernels import pack_row
        return pack_row

    @property
    def inner_numba_level(self):
        from .pack_kernels import pack_level
        return pack_level

    def inner_level_floor(self) -> np.ndarray:
        """Per SOC node, a lower bound of the inner level ``g`` under every input: the node's own
        SOC-limit violation, which ``g`` takes the larger of (:func:`inner_numpy_level`)."""
        b = self.params.battery
        s = self.inner_grid.values
        return np.maximum(b.SOC_min - s, s - b.SOC_max)

    def inner_level_low(self) -> float:
        """The SOC's lower limit: the inner level ``g`` includes its shortfall ``SOC_min -
        SOC_next`` (:func:`inner_numpy_level`)."""
        return float(self.params.battery.SOC_min)

    def terminal_level(self) -> np.ndarray:
        """Level at the last sample (:mod:`ddp.interp`): the SOC-limit violation of each node."""
        b = self.params.battery
        s = self.inner_grid.values
        g = np.maximum(b.SOC_min - s, s - b.SOC_max)
        return np.tile(g, len(self.outer_grid))

    def mechanical(self, k):
        """The model's SOC-free step at every (engine-speed node, input) for step ``k``, or for an
        array of steps at once (then the arrays gain a leading time axis)."""
        k = np.asarray(k)
        v, a, g = self.cycle.speed[k], self._accel[k], self.grade_at(k)
        if k.ndim:
            v, a = v[:, None, None], a[:, None, None]
            g = g if self._grade is None else g[:, None, None]
        w_next = self.steer_target(np.arange(len(self.outer_grid))[:, None], np.arange(self.n_inputs)[None, :])
        return ddp_mechanical_step(self.params, self.input_case, self._omega, self.input_torque, v, a, self.dt,
                                   self.options, omega_next=w_next, grade=g)

    def grade_at(self, k):
        """The road's angle (rad) over step(s) ``k``: 0.0 on a flat road."""
        return 0.0 if self._grade is None else self._grade[k]

    def evaluate_inputs(self, ks, i_w, u) -> MechanicalStep:
        """The SOC-free step at steps ``ks`` from engine-speed nodes ``i_w`` under inputs ``u``
        (arrays of one shape): what a forward pass along a path needs."""
        ks, i_w, u = (np.asarray(x) for x in (ks, i_w, u))
        return ddp_mechanical_step(self.params, self.input_case[i_w, u], self.outer_grid.values[i_w],
                                   self.input_torque[i_w, u], self.cycle.speed[ks], self._accel[ks], self.dt,
                                   self.options, omega_next=self.steer_target(i_w, u), grade=self.grade_at(ks))

    _TABLE_FIELDS = ("P_batt", "fuel_g", "miss_J", "omega_ce_next", "speed_margin", "feasible", "hard_feasible",
                     "start")

    def mechanical_blocks(self, v, a, w_on, with_off: bool, signals: tuple[str, ...] = (),
                          grade=0.0, buffers: ChunkBuffers | None = None) -> dict[str, np.ndarray]:
        """The SOC-free step for speeds ``v``, accelerations ``a`` and road angles ``grade``
        (each of shape ``(T, 1, 1)``, the grade also a scalar) at the
        "off" row (``with_off``) and at running engine speeds ``w_on`` (shape ``(R, 1)``, or None),
        every input of each row: arrays ``(T, rows, n_inputs)``. Each case is evaluated only on the
        block of the input table where it occurs (off: stay off, start; running: stop, on at each
        torque); pairs that are not evaluated (A.1: from "off" only inputs 0 and 1) hold zeros.
        A steered engine goes from the node nearest each ``w_on`` to the input's next node.
        Without ``signals`` the compiled scalar model makes them where numba is present (formulation §7, "The
        stage tables come from a compiled scalar model"), else the NumPy array model, to the bit alike."""
        nu = self.n_inputs
        n_run = 0 if w_on is None else len(w_on)
        w_next = None
        if n_run and self.speed_steps:
            i_w = np.maximum(self.outer_grid.snap(np.asarray(w_on, float)), 1)
            w_next = self.steer_target(i_w, np.arange(1, nu)[None, :])
        compiled = None if signals else self._compiled_model
        if compiled is not None:
            out = self._compiled_blocks(compiled, v, a, w_on, with_off, w_next, grade, buffers)
        else:
            out = self._numpy_blocks(v, a, w_on, with_off, w_next, signals, grade)
        if self.speed_steps:
            # a steered step lands exactly on its engine-speed node: the next-speed limits are
            # met or not, with no boundary between nodes for a level to resolve (and a limit
            # node met with margin exactly 0 would blend into its neighbours' levels)
            np.copyto(out["hard_feasible"], out["feasible"])
            out["speed_margin"][:] = -1.0
        return out

    @cached_property
    def _compiled_model(self):
        """The compiled pair model's inputs (:class:`~phev_cosim.model.pair.PairModel`), or None
        where numba is absent: the NumPy model makes the tables."""
        try:
            from . import pair_kernels  # noqa: F401 - only whether numba imports
        except ImportError:             # no numba
            return None
        return pair_model(self.params, self.options, self.dt, blank_infeasible=self.level_set)

    def _compiled_blocks(self, model, v, a, w_on, with_off, w_next, grade,
                         buffers: ChunkBuffers | None = None) -> dict[str, np.ndarray]:
        """:meth:`mechanical_blocks`'s tables from the compiled scalar model (its twin, the NumPy
        model, in :meth:`_numpy_blocks`)."""
        from .pair_kernels import stage_tables
        n_t = np.shape(v)[0]
        # the road's angle as the array model sees it: cos 1 and sin 0 on a flat road give the
        # flat arithmetic exactly; NumPy's own cos and sin
        th = np.broadcast_to(np.asarray(grade, dtype=float).reshape(-1) if np.ndim(grade) else grade, (n_t,))
        w = np.zeros(0) if w_on is None else np.asarray(w_on, dtype=float).reshape(-1)
        wt = np.zeros((len(w), self.n_inputs - 1)) if w_next is None else w_next
        return stage_tables(model, np.reshape(v, -1), np.reshape(a, -1), np.cos(th), np.sin(th), w, with_off,
                            self.input_torque[1], wt, buffers)

    def _numpy_blocks(self, v, a, w_on, with_off, w_next, signals, grade) -> dict[str, np.ndarray]:
        """:meth:`mechanical_blocks`'s tables (and any ``signals``) from the array model, block by block."""
        nu = self.n_inputs
        n_run = 0 if w_on is None else len(w_on)
        shape = (np.shape(v)[0], int(with_off) + n_run, nu)
        out = {name: np.zeros(shape, bool if name in ("feasible", "hard_feasible", "start") else float)
               for name in self._TABLE_FIELDS + signals}
        r0 = int(with_off)
        blocks = []
        if with_off:
            blocks += [(OFF2OFF, slice(0, 1), slice(0, 1), 0.0, 0.0), (OFF2ON, slice(0, 1), slice(1, 2), 0.0, 0.0)]
        if n_run:
            blocks += [(ON2OFF, slice(r0, r0 + n_run), slice(0, 1), w_on, 0.0),
                       (ON2ON, slice(r0, r0 + n_run), slice(1, nu), w_on, self.input_torque[1, None, 1:])]
        for case, rows, cols, w, T_e in blocks:
            m = ddp_mechanical_step(self.params, case, w, T_e, v, a, self.dt, self.options,
                                    omega_next=w_next if case == ON2ON else None, grade=grade)
            blk = out["P_batt"][:, rows, cols].shape
            for name in self._TABLE_FIELDS:
                out[name][:, rows, cols] = np.broadcast_to(getattr(m, name), blk)
            for name in signals:
                out[name][:, rows, cols] = np.broadcast_to(m.signals[name], blk)
        if self.level_set:
            self._blank(out, w_on, with_off)
        return out

    @staticmethod
    def _blank(out: dict[str, np.ndarray], w_on, with_off: bool) -> None:
        """A level-set table's pairs that are not hard-feasible, blank (formulation §7, "Blank
        pairs"; the compiled model gives them so, :func:`~phev_cosim.model.pair.pair_model`)."""
        off = ~out["hard_feasible"]
        w0 = np.concatenate([[0.0] if with_off else [], [] if w_on is None else np.reshape(w_on, -1)])
        for name in ("P_batt", "fuel_g", "miss_J", "speed_margin"):
            out[name][off] = 0.0
        out["omega_ce_next"][:] = np.where(off, w0[None, :, None], out["omega_ce_next"])
        out["feasible"][off] = False

    def _mechanical_unique(self, ks: np.ndarray, buffers: ChunkBuffers | None = None
                           ) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """The SOC-free tables of the distinct steps among ``ks`` (:meth:`mechanical_blocks` on the
        whole engine-speed mesh, shape ``(n_distinct, n_w, n_inputs)``) and, per step of ``ks``,
        its row among them."""
        # a cycle repeats (speed, acceleration[, grade]) triples (standstill above all): evaluate each once
        va, inv = np.unique(self._step_triples(ks), axis=0, return_inverse=True)
        g = 0.0 if self._grade is None else va[:, 2, None, None]
        out = self.mechanical_blocks(va[:, 0, None, None], va[:, 1, None, None], self.outer_grid.values[1:, None], True,
                                     grade=g, buffers=buffers)
        return out, inv.ravel()

    def _step_triples(self, ks: np.ndarray) -> np.ndarray:
        """Per step of ``ks``, what its SOC-free model depends on: speed, acceleration and, on a
        graded road, the grade (one row each)."""
        cols = [self.cycle.speed[ks], self._accel[ks]] + ([] if self._grade is None else [self._grade[ks]])
        return np.stack(cols, axis=1)

    @cached_property
    def _buffers(self) -> ChunkBuffers:
        """The stage chunks' memory, reused from chunk to chunk, made for the most distinct steps
        of any chunk of the cycle (not more)."""
        most = max(len(np.unique(self._step_triples(np.arange(c, min(c + STAGE_CHUNK, self.n_steps))), axis=0))
                   for c in range(0, self.n_steps, STAGE_CHUNK))
        return ChunkBuffers(most)

    def _mechanical_tables(self, ks: np.ndarray) -> dict[str, np.ndarray]:
        """The SOC-free tables of steps ``ks``, shape ``(len(ks), n_w, n_inputs)``."""
        out, inv = self._mechanical_unique(ks)
        return {name: arr[inv] for name, arr in out.items()}

    def mechanical_row(self, k: int, omega: float, on: bool, signals: tuple[str, ...] = (),
                       keep: bool = True) -> dict[str, np.ndarray]:
        """The SOC-free step ``k`` from one state (engine ``on`` at ``omega``, else off), every
        input: arrays of shape ``(n_inputs,)``, as the rows of :meth:`mechanical_blocks`
        (read-only: a prediction and its replays ask for the same rows, which are kept unless
        ``keep`` is False)."""
        key = (int(k), float(omega), bool(on), tuple(signals))
        hit = self._rows.get(key)
        if hit is not None:
            self._rows.move_to_end(key)
            return hit
        v = np.array([[[self.cycle.speed[k]]]])
        a = np.array([[[self._accel[k]]]])
        g = 0.0 if self._grade is None else np.array([[[self._grade[k]]]])
        out = self.mechanical_blocks(v, a, np.array([[omega]]) if on else None, not on, signals, grade=g)
        row = {name: arr[0, 0] for name, arr in out.items()}
        for arr in row.values():
            arr.flags.writeable = False
        if not keep:
            return row
        self._rows[key] = row
        if len(self._rows) > ROW_CACHE:
            self._rows.popitem(last=False)
        return row

    def input_signals(self, k: int, omega: float, on: bool, u: int, names: tuple[str, ...]) -> dict[str, float]:
        """Signals ``names`` of input ``u`` of the row :meth:`mechanical_row` gives for the same
        state: that one input evaluated alone (a policy needs them for the input it chose only;
        the model's scalar and array paths agree to the bit, tests/test_twins.py)."""
        if on:
            row = max(1, int(self.outer_grid.snap(np.asarray(omega, float))))
            w, w_next = float(omega), None
            if self.input_case[row, u] == ON2ON and self.speed_steps:
                w_next = float(self.steer_target(row, u))
        else:
            row, w, w_next = 0, 0.0, None
        case = int(self.input_case[row, u])
        m = ddp_mechanical_step(self.params, case, w, float(self.input_torque[row, u]), float(self.cycle.speed[k]),
                                float(self._accel[k]), self.dt, self.options, omega_next=w_next,
                                grade=0.0 if self._grade is None else float(self._grade[k]))
        return {name: float(m.signals[name]) for name in names}

    def input_signals_along(self, ks, omega, on, u, names: tuple[str, ...]) -> dict[str, np.ndarray]:
        """:meth:`input_signals` along a path: steps ``ks``, states (``on`` at ``omega``) and
        inputs ``u``, arrays of one length; the same numbers as one call per step (tested), in
        two array calls of the model (steered running inputs, and all others)."""
        ks, omega, u = np.asarray(ks, np.int64), np.asarray(omega, float), np.asarray(u, np.int64)
        on = np.asarray(on, bool)
        row = np.where(on, np.maximum(1, self.outer_grid.snap(np.where(on, omega, 0.0))), 0)
        w = np.where(on, omega, 0.0)
        case = self.input_case[row, u]
        steered = on & (case == ON2ON) & bool(self.speed_steps)
        out = {name: np.empty(len(ks)) for name in names}
        for sel, w_next in ((steered, self.steer_target(row, u)), (~steered, None)):
            if not sel.any():
                continue
            k = ks[sel]
            m = ddp_mechanical_step(self.params, case[sel], w[sel], self.input_torque[row, u][sel], self.cycle.speed[k],
                                    self._accel[k], self.dt, self.options,
                                    omega_next=None if w_next is None else w_next[sel],
                                    grade=0.0 if self._grade is None else self._grade[k])
            for name in names:
                out[name][sel] = m.signals[name]
        return out

    def forced_drop(self, start: np.ndarray) -> np.ndarray:
        """The SOC drop a start books where the forced start drop is on (one mesh step), else 0."""
        return np.where(start & self.options.forced_start_soc_drop, self.d_soc, 0.0)

    def _stage_fields(self, m: dict[str, np.ndarray], case: np.ndarray, valid: np.ndarray,
                      buffers: ChunkBuffers | None = None) -> dict:
        """A stage's fields from the SOC-free tables ``m`` (any leading shape ending in the
        engine-speed rows and inputs), their input cases ``case`` and validity ``valid``."""
        lvl = self.level_set    # level set: the next-speed limits are continuous (ddp.interp)
        if self._compiled_model is not None and self.interpolation != "soc+omega" and m["P_batt"].ndim == 3:
            return self._compiled_fields(m, valid, lvl, buffers)
        drop = self.forced_drop(m["start"])
        aux = np.stack([m["P_batt"], drop], axis=-1)
        return {
            "cost": self.step_cost(m["fuel_g"], m["miss_J"]),
            "feasible": (m["hard_feasible"] if lvl else m["feasible"]) & valid,
            "level1": m["speed_margin"] if lvl else None,
            "next1_w": self.outer_next(m["omega_ce_next"], np.broadcast_to(case, m["P_batt"].shape)),
            "aux": aux,
        }

    def _compiled_fields(self, m: dict[str, np.ndarray], valid: np.ndarray, lvl: bool,
                         buffers: ChunkBuffers | None = None) -> dict:
        """:meth:`_stage_fields` of a stage chunk (``(steps, rows, n_inputs)``) by its compiled
        twin, one pass instead of NumPy's several (the same numbers, ``tests/test_pair.py``)."""
        from .stage_kernels import stage_fields
        P = m["P_batt"]
        g = self.outer_grid
        cost = chunk_array(buffers, "cost", P.shape, np.float64)
        next1 = chunk_array(buffers, "next1", P.shape, np.int64)
        feas = chunk_array(buffers, "feasible", P.shape, np.bool_)
        aux = chunk_array(buffers, "aux", P.shape + (2,), np.float64)
        stage_fields(m["fuel_g"], m["miss_J"], P, m["start"], m["hard_feasible"] if lvl else m["feasible"],
                     np.ascontiguousarray(valid), m["omega_ce_next"], float(self.params.grams_to_gallons),
                     TRACE_MISS_COST, self.d_soc if self.options.forced_start_soc_drop else 0.0, g.values,
                     bool(g.uniform), float(g.x0), float(g.dx) if g.dx else 1.0, cost, feas, next1, aux)
        return {"cost": cost, "feasible": feas, "level1": m["speed_margin"] if lvl else None,
                "next1_w": (next1, None), "aux": aux}

    def stage(self, k: int) -> Stage:
        # The model runs for STAGE_CHUNK steps at once (vectorised over time too: the mechanical
        # part depends on the cycle only, not on the recursion), then serves them one by one.
        c0 = (k // STAGE_CHUNK) * STAGE_CHUNK
        if self._chunk is None or self._chunk[0] != c0:
            # a chunk is tens of MB: the one before is let go first, so that a solve's peak
            # holds one chunk, not two, and its memory is written again (self._buffers)
            self._chunk = None
            buffers = self._buffers
            if c0 == 0:
                # a backward solve's last chunk: made in memory of its own size, and the reused
                # memory given back, so that what stays with the problem after a solve (this
                # chunk, which a prediction may read) is no more than the chunk itself
                buffers.clear()
                buffers = None
            ks = np.arange(c0, min(c0 + STAGE_CHUNK, self.n_steps))
            # the stage fields of the distinct steps only; a step reads its row among them (steps
            # alike share those arrays, which the solver only reads)
            tables, inv = self._mechanical_unique(ks, buffers)
            fields = self._stage_fields(tables, self.input_case, self.input_valid, buffers)
            # the level field copied out of the tables (as a view of one of their fields it would
            # keep the tables' memory from the next chunk), and the tables' views let go
            if fields["level1"] is not None:
                lv = chunk_array(buffers, "level1", fields["level1"].shape, np.float64)
                np.copyto(lv, fields["level1"])
                fields["level1"] = lv
            del tables
            # the rise bound of the chunk's distinct steps at once where that is small (one call,
            # not one per step); else per step: per band of SOC nodes, a chunk's can be hundreds of MB
            n_b = len(self._rise_extremes[0]) if self.level_set else 0
            whole = self.level_set and fields["aux"][..., 0].size * n_b * 8 <= RISE_CHUNK_BYTES
            self._chunk = (c0, fields, inv, self._rise_max(fields["aux"], buffers) if whole else None)
        c, rise = self._chunk[1], self._chunk[3]
        i = int(self._chunk[2][k - c0])
        nxt, w = c["next1_w"]
        rise2 = None
        if self.level_set:
            rise2 = rise[i] if rise is not None else self._rise_max(c["aux"][i])
        return Stage(cost=c["cost"][i], feasible=c["feasible"][i], valid=self.input_valid,
                     next1=nxt[i], aux=c["aux"][i], next1_w=None if w is None else w[i],
                     level1=None if c["level1"] is None else c["level1"][i], rise2=rise2,
                     rise2_band=self.rise_band if self.level_set else None)

    def stage_row(self, k: int, i1: int) -> Stage:
        """:meth:`stage` ``k`` at engine-speed node ``i1`` alone (arrays of one row, the same
        numbers): what a forward pass along the mesh reads, one row per step."""
        on = i1 > 0
        # not kept: a forward pass on the mesh reads each row once, and the rows kept are the
        # interpolating policy's, which a prediction and its replays share
        m = self.mechanical_row(k, float(self.outer_grid.values[i1]) if on else 0.0, on, keep=False)
        m = {name: arr[None, :] for name, arr in m.items()}
        rows = slice(i1, i1 + 1)
        c = self._stage_fields(m, self.input_case[rows], self.input_valid[rows])
        nxt, w = c["next1_w"]
        return Stage(cost=c["cost"], feasible=c["feasible"], valid=self.input_valid[rows], next1=nxt, aux=c["aux"],
                     next1_w=w, level1=c["level1"], rise2=self._rise_max(c["aux"]) if self.level_set else None,
                     rise2_band=self.rise_band if self.level_set else None)

    def inner_tables(self) -> np.ndarray:
        return pack_tables(self.params, self.inner_grid, self.dt)

    def _rise_max(self, aux: np.ndarray, buffers: ChunkBuffers | None = None) -> np.ndarray:
        """:func:`pack_rise_max` of one step (per band of :attr:`rise_band` SOC nodes, if set),
        by its compiled twin where numba imports."""
        tab = self._pack_tab
        if self._compiled_model is None:
            return pack_rise_max(aux, tab, self.rise_band)
        from .stage_kernels import rise_max
        P = np.ascontiguousarray(aux[..., 0]).reshape(-1)
        drop = np.ascontiguousarray(aux[..., 1]).reshape(-1)
        ext = self._rise_extremes
        n_b = ext[0].shape[0]
        out = chunk_array(buffers, "rise", aux.shape[:-1] + (n_b,), np.float64).reshape(-1, n_b)
        rise_max(P, drop, *ext, float(tab[0, 3]), out)
        return out.reshape(aux.shape[:-1]) if self.rise_band is None else out.reshape(aux.shape[:-1] + (-1,))

    @cached_property
    def _rise_extremes(self) -> tuple[np.ndarray, ...]:
        return rise_band_extremes(self._pack_tab, self.rise_band or len(self._pack_tab))

    @cached_property
    def _pack_tab(self) -> np.ndarray:
        return self.inner_tables()

    def terminal_cost(self) -> np.ndarray:
        return np.zeros(len(self.outer_grid) * len(self.inner_grid))   # a PHEV may end anywhere

    def metadata(self) -> dict:
        speed_hash = hashlib.sha256(np.ascontiguousarray(self.cycle.speed).tobytes()).hexdigest()[:16]
        meta = {
            "params_sha256": self.params.sha256, "cycle": self.cycle.name, "cycle_sha": speed_hash,
            "dt": self.dt, "mesh": [self.mesh.n_w, self.mesh.n_s, self.mesh.n_T],
            "options": repr(self.options),
            # the code the numbers depend on, by content (model, dp, ddp): a fix there is a new key
            "source_sha": solution_source_hash(),
        }
        if self._grade is not None:     # absent on a flat road
            meta["grade_sha"] = hashlib.sha256(np.ascontiguousarray(self._grade).tobytes()).hexdigest()[:16]
        if self.speed_steps:        # absent for the thesis's formulation
            meta["speed_steps"] = self.speed_steps
        if self.trace_miss:
            meta["trace_miss"] = True
        if self.level_set:          # absent for "nearest"
            meta["interpolation"] = self.interpolation
        return meta

