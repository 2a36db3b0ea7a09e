"""The DDP's policy as a feedback law: the input to apply at step ``k`` from a plant's state (formulation §9).

One decision, used by the closed-loop replay (:func:`phev_cosim.validation.replay.replay`) and by
the policy FMU (``fmu_src/phev_policy.py``) alike, so that the FMU makes the replay's choice:

- nearest-node DDP: snap the state to the mesh (engine off -> the off node, a running engine
  never to "off"), take that node's stored input; at an infeasible node, the input of the
  nearest feasible node with the engine in the same on/off state (:func:`nearest_feasible`);
- interpolating DDP: one DDP step re-chosen at the state itself
  (:meth:`phev_cosim.dp.policy.InterpolatedPolicy.choose_with_fallback`).

The input index becomes plant commands by :func:`input_command`. NumPy only (the FMU bundles it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddp import Solution

from .policy import InterpolatedPolicy
from .problem import PHEVProblem


@dataclass(frozen=True)
class Command:
    """What the policy applies over one step, and how it got there."""

    u: int                  # input index (into the problem's input table at node ``node``)
    node: int               # engine-speed node whose input table ``u`` indexes
    engine_on: bool
    T_e: float              # engine torque command (N*m)
    omega_cmd: float        # engine-speed command at the end of the step (rad/s; 0 unless steered)
    fallback: str = ""      # why the state's own input was not used ("" if it was)


def input_command(problem: PHEVProblem, i_w: int, u: int) -> tuple[bool, float, float]:
    """Engine command, torque and engine-speed command for input ``u`` taken from engine-speed
    node ``i_w`` (A.1; formulation §7).

    Input 0 is "off"; from the off node input 1 is a start (no torque), from an on node input
    ``u`` is "on at the input's torque", and with a steered engine speed "go to the input's next
    node" (the speed command; 0 otherwise). Applied to an FMU whose engine is in the other state
    (a fallback of last resort) the same rule gives the natural meaning (start, or idle at 0 N*m).
    """
    if u == 0:
        return False, 0.0, 0.0
    if i_w == 0:
        return True, 0.0, 0.0
    return True, float(problem.input_torque[i_w, u]), float(problem.steer_target(i_w, u))


def state_nodes(problem: PHEVProblem, omega: float, soc: float, on: bool) -> tuple[int, int]:
    """The mesh node of a plant state: engine off -> node 0; a running engine never snaps to "off"."""
    i_w = int(problem.outer_grid.snap(omega)) if on else 0
    if on and i_w == 0:
        i_w = 1
    return i_w, int(problem.inner_grid.snap(soc))


def nearest_feasible(problem: PHEVProblem, feas: np.ndarray, on: bool, w: float, s: float) -> tuple[int, int, str] | None:
    """Nearest feasible node in mesh steps, engine state kept if at all possible."""
    n_s = len(problem.inner_grid)
    f = feas.reshape(-1, n_s)
    wv, sv = problem.outer_grid.values, problem.inner_grid.values
    dw = problem.outer_grid.values[2] - problem.outer_grid.values[1]
    dist_w = ((wv - w) / dw) ** 2
    dist_s = ((sv - s) / problem.d_soc) ** 2
    rows = np.arange(1, len(wv)) if on else np.array([0])
    for cand, why in ((rows, "same engine state"), (np.arange(len(wv)), "no feasible node with the engine "
                                                                            + ("on" if on else "off"))):
        sub = f[cand]
        if sub.any():
            d = dist_w[cand][:, None] + dist_s[None, :]
            d = np.where(sub, d, np.inf)
            a, b = np.unravel_index(int(np.argmin(d)), d.shape)
            return int(cand[a]), int(b), why
    return None


class Controller:
    """The closed-loop decision of a solved DDP (see the module docstring).

    ``sol`` must carry the feasibility mask of every step (nearest-node DDP,
    ``solve(..., store_feasible=True)``) or J and L of every step (interpolating DDP).
    """

    def __init__(self, problem: PHEVProblem, sol: Solution):
        self.problem, self.sol = problem, sol
        self.policy = InterpolatedPolicy(problem, sol) if problem.level_set else None
        if self.policy is None and sol.feasible is None:
            raise ValueError("Controller: the solution has no per-step feasibility mask; solve with store_feasible=True")

    @property
    def n_steps(self) -> int:
        return self.sol.n_steps

    def decide(self, k: int, omega: float, soc: float, on: bool) -> Command:
        """The input at step ``k`` from the state (engine ``on`` at ``omega`` rad/s, ``soc``)."""
        pr, reason = self.problem, ""
        if self.policy is not None:
            c, reason = self.policy.choose_with_fallback(k, omega, soc, on, signals=False)
            node, u = c.node, c.u
        else:
            n_s = self.sol.n2
            i_w, i_s = state_nodes(pr, omega, soc, on)
            feas = self.sol.feasible_at(k)
            node, i_s_cmd = i_w, i_s
            if not feas[i_w * n_s + i_s]:
                found = nearest_feasible(pr, feas, on, omega, soc)
                if found is None:
                    reason = "no feasible node at this step"
                else:
                    node, i_s_cmd, why = found
                    reason = f"node ({i_w},{i_s}) infeasible; used ({node},{i_s_cmd}), {why}"
            u = int(self.sol.policy[k, node * n_s + i_s_cmd])
        engine_on, T, w_cmd = input_command(pr, node, u)
        return Command(u=u, node=node, engine_on=engine_on, T_e=T, omega_cmd=w_cmd, fallback=reason)
