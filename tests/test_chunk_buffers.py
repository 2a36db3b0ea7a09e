"""The stage chunks' reused memory: the same memory only where no one still holds a view of it."""
import numpy as np
import pytest

from phev_cosim.dp.chunk_buffers import ChunkBuffers
from phev_cosim.dp.problem import STAGE_CHUNK, MeshSpec
from phev_cosim.dp.variants import VARIANTS


def test_a_buffer_is_handed_out_again_only_once_its_views_are_gone():
    pool = ChunkBuffers(steps=4)
    a = pool.take("x", (2, 3), np.float64)
    assert a.shape == (2, 3) and a.flags.c_contiguous
    assert a.base.size == 4 * 3                  # room for 4 steps along axis 0
    held = a.base.ctypes.data
    b = pool.take("x", (3, 3), np.float64)       # a is alive: new memory, a untouched
    a[:] = 1.0
    b[:] = 2.0
    assert b.base.ctypes.data != held and (a == 1.0).all()
    addr = b.base.ctypes.data
    del a, b
    c = pool.take("x", (4, 3), np.float64)       # nothing alive: the same memory, all 4 steps
    assert c.base.ctypes.data == addr
    del c
    d = pool.take("x", (1, 3, 2), np.float64, steps_axis=1)   # 3 steps of 2 numbers: fits
    assert d.base.ctypes.data == addr and d.shape == (1, 3, 2)
    del d
    e = pool.take("x", (4, 3), np.int64)         # another dtype: new memory
    assert e.dtype == np.int64 and e.base.ctypes.data != addr
    f = pool.take("y", (5, 2), np.bool_)         # more steps than asked for at the start
    assert f.shape == (5, 2) and f.base.size == 10


def test_a_view_of_a_view_keeps_its_buffer_from_being_handed_out():
    """What a stage holds: a row of a chunk's array, whose own array is gone."""
    pool = ChunkBuffers(steps=4)
    row = pool.take("x", (4, 3), np.float64)[1]
    row[:] = 7.0
    addr = row.base.ctypes.data
    again = pool.take("x", (4, 3), np.float64)
    again[:] = 0.0
    addr2 = again.base.ctypes.data
    assert addr2 != addr and (row == 7.0).all()
    del row, again
    assert pool.take("x", (4, 3), np.float64).base.ctypes.data == addr2


@pytest.mark.parametrize("variant", ["recommended", "interp"])
def test_a_stage_a_caller_keeps_is_never_overwritten_by_a_later_chunk(params, udds, variant):
    """One stage kept from each of four chunks, all of moving steps (a standstill's rows would be
    alike in every chunk, so overwriting one would go unseen), asked for in a solve's order, each
    equal to the same step's stage from a problem of its own (one chunk made, nothing reused)."""
    cyc = udds.window(100, 100 + 3 * STAGE_CHUNK + 10)
    prob = VARIANTS[variant].problem(params, cyc, MeshSpec(n_s=31))
    steps = [3 * STAGE_CHUNK + 5, 2 * STAGE_CHUNK + 40, STAGE_CHUNK + 1, 10]
    kept = [prob.stage(k) for k in steps]
    for k, st in zip(steps, kept):
        ref = VARIANTS[variant].problem(params, cyc, MeshSpec(n_s=31)).stage(k)
        for name in ("cost", "feasible", "next1", "aux", "level1", "rise2"):
            assert np.array_equal(getattr(st, name), getattr(ref, name)), (k, name)


def test_a_problems_chunk_memory_is_made_for_its_most_distinct_steps(params, udds):
    """Made for the most distinct (speed, acceleration) steps of any chunk, counted here by a set
    of pairs: a standstill's chunk needs memory for one step, not 64."""
    made = {}
    for lo, hi in ((0, 18), (0, 2 * STAGE_CHUNK + 20), (300, 300 + STAGE_CHUNK + 5)):
        cyc = udds.window(lo, hi)
        prob = VARIANTS["recommended"].problem(params, cyc, MeshSpec(n_s=31))
        steps = range(cyc.n_samples - 1)
        most = max(len({(cyc.speed[k], cyc.accel[k]) for k in steps[c:c + STAGE_CHUNK]})
                   for c in range(0, len(steps), STAGE_CHUNK))
        made[lo, hi] = prob._buffers.steps
        assert made[lo, hi] == most, (lo, hi)
    assert made[0, 18] == 1                      # UDDS opens with a standstill
