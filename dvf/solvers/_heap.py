"""Indexed binary min-heap of event times keyed by interface index (numba).

The heap holds at most one entry per interface ``j`` (0..N). ``key[p]`` and
``ident[p]`` are the time and interface at heap position ``p``; ``pos[j]`` is
the position of interface ``j`` or -1 if it has no pending event. Ties in time
are broken by the smaller interface index, so the order of simultaneous events
is deterministic. ``size`` is a one-element int64 array.
"""

from numba import njit


@njit(cache=True, inline="always")
def _less(key, ident, i, j):
    return key[i] < key[j] or (key[i] == key[j] and ident[i] < ident[j])


@njit(cache=True, inline="always")
def _swap(key, ident, pos, i, j):
    ki = key[i]
    key[i] = key[j]
    key[j] = ki
    ii = ident[i]
    ident[i] = ident[j]
    ident[j] = ii
    pos[ident[i]] = i
    pos[ident[j]] = j


@njit(cache=True, inline="always")
def _sift_up(key, ident, pos, p):
    while p > 0:
        parent = (p - 1) >> 1
        if _less(key, ident, p, parent):
            _swap(key, ident, pos, p, parent)
            p = parent
        else:
            break


@njit(cache=True, inline="always")
def _sift_down(key, ident, pos, p, size):
    while True:
        c = 2 * p + 1
        if c >= size:
            break
        if c + 1 < size and _less(key, ident, c + 1, c):
            c += 1
        if _less(key, ident, c, p):
            _swap(key, ident, pos, p, c)
            p = c
        else:
            break


@njit(cache=True, inline="always")
def heap_set(key, ident, pos, size, j, t):
    """Insert interface ``j`` with time ``t``, or move it to time ``t``."""
    p = pos[j]
    if p < 0:
        p = size[0]
        size[0] += 1
        key[p] = t
        ident[p] = j
        pos[j] = p
        _sift_up(key, ident, pos, p)
    else:
        old = key[p]
        key[p] = t
        if t < old:
            _sift_up(key, ident, pos, p)
        else:
            _sift_down(key, ident, pos, p, size[0])


@njit(cache=True, inline="always")
def heap_remove(key, ident, pos, size, j):
    """Remove interface ``j`` if it has a pending event."""
    p = pos[j]
    if p < 0:
        return
    last = size[0] - 1
    pos[j] = -1
    size[0] = last
    if p != last:
        moved = ident[last]
        key[p] = key[last]
        ident[p] = moved
        pos[moved] = p
        _sift_up(key, ident, pos, p)
        _sift_down(key, ident, pos, pos[moved], last)
