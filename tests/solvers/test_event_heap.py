"""The event queue (radix heap), both ways of keeping its buckets (lists and blocks),
against a plain reference under random operations."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from dvf.solvers.event import _heap as H
from dvf.solvers.event import _layout as L


@njit
def _apply(F, I, ctr, n, ops, front):
    """ops rows: (kind, j, dt): 0 = set j to last + dt, 1 = remove j, 2 = pop min,
    3 = compact the blocks (block queue only).
    ``front``: the block queue's front, filled to ``front[0]`` entries and holding up to
    ``front[1]`` (0: as the solver sets them). Returns the popped (time, interface) pairs
    and how many sets lowered ``last``."""
    H.heap_clear(F, I, ctr, n)
    if front[0] > 0:
        ctr[L.C_FK] = front[0]
        ctr[L.C_FCAP] = front[1]
    out = np.full((ops.shape[0], 2), -1.0)
    now = 0.0
    lowered = 0
    for i in range(ops.shape[0]):
        kind = int(ops[i, 0])
        j = int(ops[i, 1])
        if kind == 0:
            before = ctr[L.C_LAST]
            H.heap_set(F, I, ctr, j, now + ops[i, 2])
            lowered += ctr[L.C_LAST] < before
        elif kind == 1:
            H.heap_remove(F, I, ctr, j)
        elif kind == 3:
            H._compact(F, ctr)
        else:
            t, k = H.heap_min(F, I, ctr)
            if k >= 0:
                now = t
                H.heap_remove(F, I, ctr, k)
                out[i, 0] = t
                out[i, 1] = k
    return out, lowered


def _queue(n, blocks):
    ctr = np.zeros(L.ctr_size(n, blocks), np.int64)
    ctr[L.C_HKIND] = blocks
    return ctr


def _check(n, ops, ctr, front=(0, 0)):
    """Run ``ops`` on a queue over ``ctr`` and compare every pop with a dict; returns how
    many sets lowered ``last``."""
    F = np.zeros((L.N_F, n + 1))
    I = np.full((L.N_I, n + 1), -1, np.int32)
    got, lowered = _apply(F, I, ctr, n, np.array(ops, dtype=float), np.array(front, np.int64))
    pending = {}
    now = 0.0
    for i, (kind, j, dt) in enumerate(ops):
        if kind == 0:
            pending[j] = now + dt
        elif kind == 1:
            pending.pop(j, None)
        elif kind == 3:
            pass
        elif pending:
            k = min(pending, key=lambda x: (pending[x], x))  # ties: smaller interface
            now = pending.pop(k)
            assert (got[i, 0], got[i, 1]) == (now, k), (i, got[i], now, k)
        else:
            assert got[i, 1] == -1
    assert ctr[L.C_HSIZE] == len(pending)
    return lowered


OPS = st.tuples(st.sampled_from([0, 0, 1, 2, 2]), st.integers(0, 30),
                st.sampled_from([0.0, 1e-300, 1e-9, 0.5, 1.0, 3.0, 1e6]))


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 30).flatmap(lambda n: st.tuples(st.just(n), st.lists(
    OPS.map(lambda op: (op[0], op[1] % (n + 1), op[2])), min_size=1, max_size=200))))
def test_radix_heap_pops_like_a_sorted_reference(case):
    """Both kinds; the block queue also with fronts of one and two entries that may grow
    to two and three, so entries below ``last`` fill them and ``last`` is lowered."""
    n, ops = case
    for blocks in (False, True):
        _check(n, ops, _queue(n, blocks))
    for front in ((1, 2), (2, 3)):
        _check(n, ops, _queue(n, True), front)


@pytest.mark.parametrize("seed", range(6))
def test_the_block_queues_front_lowers_last_when_full_and_pops_right(seed):
    """Keys below ``last`` go to the front; a full front lowers ``last`` (``_relast``)
    and gives its last entry back to the blocks. Many pops and near-future sets make
    both happen often; every pop must match the reference."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 31))
    steps = [0.0, 1e-300, 1e-9, 0.5, 1.0, 3.0, 1e6]
    ops = [(int(rng.choice([0, 0, 0, 1, 2, 2])), int(rng.integers(0, n + 1)),
            float(rng.choice(steps))) for _ in range(4000)]
    assert _check(n, ops, _queue(n, True), (2, 3)) > 0


@pytest.mark.parametrize("seed", range(12))
def test_radix_heap_compacts_when_its_blocks_run_out(seed):
    """Moved and removed entries stay behind until their bucket is emptied; thousands of
    operations on a few interfaces fill the blocks, and compaction keeps every pop right."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 31))
    steps = [0.0, 1e-300, 1e-9, 0.5, 1.0, 3.0, 1e6]
    # moves alone first, more than the blocks hold (about 2100 entries at n <= 30)
    ops = [(0, int(rng.integers(0, n + 1)), float(rng.choice(steps[3:]))) for _ in range(3000)]
    ops += [(int(rng.choice([0] * 6 + [1, 2, 2])), int(rng.integers(0, n + 1)),
             float(rng.choice(steps))) for _ in range(6000)]
    ctr = _queue(n, True)
    _check(n, ops, ctr)
    assert ctr[L.C_COMPACT] > 0


def test_a_compaction_keeps_the_entries_at_the_last_minimum():
    """Compacting clears the mask bit of each bucket it leaves empty, bucket 64 too; a
    shift by 64 is a shift by 0 on x86, so that once cleared bucket 0's bit: the entries
    at the last minimum were lost, and here the queue, never empty, looped for ever."""
    ops = [(0, 1, 0.0), (0, 2, 1.0), (3, 0, 0.0), (2, 0, 0.0), (2, 0, 0.0), (2, 0, 0.0)]
    ctr = _queue(8, True)
    _check(8, ops, ctr)
    assert ctr[L.C_COMPACT] == 1


@njit
def _fill_both(F1, I1, c1, F2, I2, c2, n, keys, last):
    """Queue ``keys`` (inf: none) from an empty queue with ``last`` set, once by
    ``heap_fill`` and once by a ``heap_set`` per interface in order."""
    H.heap_clear(F1, I1, c1, n)
    H.heap_clear(F2, I2, c2, n)
    c1[L.C_LAST] = H.key_bits(last)
    c2[L.C_LAST] = H.key_bits(last)
    for j in range(n + 1):
        F1[L.F_HKEY, j] = keys[j]
        if keys[j] < np.inf:
            H.heap_set(F2, I2, c2, j, keys[j])
    H.heap_fill(F1, I1, c1, n)


@pytest.mark.parametrize("blocks", [False, True])
@pytest.mark.parametrize("seed", range(8))
def test_filling_the_queue_at_once_is_a_set_per_interface(blocks, seed):
    """The solver's set-up queues every first meeting time at once (``heap_fill``): the
    queue it leaves is the one a ``heap_set`` per interface, in order, would leave, word
    for word (so every pop after it too), and pops by (time, interface)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    keys = rng.choice([1e-3, 0.5, 0.5, 1.0, 2.0, 7.0, 1e6], n + 1) * rng.choice([1.0, 1.5], n + 1)
    keys[rng.random(n + 1) < 0.4] = np.inf
    last = float(keys.min()) if np.isfinite(keys).any() else 0.0
    states = [(np.zeros((L.N_F, n + 1)), np.full((L.N_I, n + 1), -1, np.int32), _queue(n, blocks))
              for _ in range(2)]
    _fill_both(*states[0], *states[1], n, keys, last)
    for a, b in zip(states[0], states[1]):
        assert np.array_equal(a, b)
    F, I, ctr = states[0]
    got = []
    while ctr[L.C_HSIZE] > 0:
        t, j = H.heap_min_call(F, I, ctr)
        got.append((t, j))
        H.heap_remove(F, I, ctr, j)
    want = sorted((keys[j], j) for j in range(n + 1) if keys[j] < np.inf)
    assert got == want
