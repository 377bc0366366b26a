"""Indexed 4-ary min-heap of event times keyed by interface index (numba).

The heap holds at most one entry per interface ``j`` (0..N): ``F[F_HKEY, p]``
and ``I[I_HID, p]`` are the time and interface at heap position ``p``;
``I[I_HPOS, j]`` is the position of interface ``j`` or -1 if it has no pending
event; ``ctr[C_HSIZE]`` is the number of entries. Ties in time go to the
smaller interface index, so simultaneous events are processed in a fixed order.

Four children per node: half the depth of a binary heap, and the children of
a node share a cache line; measured faster than binary on the event loop.
"""

from ._layout import C_HSIZE, F_HKEY, I_HID, I_HPOS, jit_inline


@jit_inline
def _less(F, I, p, q):
    kp = F[F_HKEY, p]
    kq = F[F_HKEY, q]
    return kp < kq or (kp == kq and I[I_HID, p] < I[I_HID, q])


@jit_inline
def _swap(F, I, p, q):
    k = F[F_HKEY, p]
    F[F_HKEY, p] = F[F_HKEY, q]
    F[F_HKEY, q] = k
    i = I[I_HID, p]
    I[I_HID, p] = I[I_HID, q]
    I[I_HID, q] = i
    I[I_HPOS, I[I_HID, p]] = p
    I[I_HPOS, I[I_HID, q]] = q


@jit_inline
def _sift_up(F, I, p):
    while p > 0:
        parent = (p - 1) >> 2
        if _less(F, I, p, parent):
            _swap(F, I, p, parent)
            p = parent
        else:
            break


@jit_inline
def _sift_down(F, I, p, size):
    while True:
        c = 4 * p + 1
        if c >= size:
            break
        best = c
        last = min(c + 4, size)
        for q in range(c + 1, last):
            if _less(F, I, q, best):
                best = q
        if _less(F, I, best, p):
            _swap(F, I, p, best)
            p = best
        else:
            break


@jit_inline
def heap_set(F, I, ctr, j, t):
    """Insert interface ``j`` with time ``t``, or move it to time ``t``."""
    p = I[I_HPOS, j]
    if p < 0:
        p = ctr[C_HSIZE]
        ctr[C_HSIZE] = p + 1
        F[F_HKEY, p] = t
        I[I_HID, p] = j
        I[I_HPOS, j] = p
        _sift_up(F, I, p)
    else:
        old = F[F_HKEY, p]
        F[F_HKEY, p] = t
        if t < old:
            _sift_up(F, I, p)
        elif t > old:
            _sift_down(F, I, p, ctr[C_HSIZE])


@jit_inline
def heap_remove(F, I, ctr, j):
    """Remove interface ``j`` if it has a pending event."""
    p = I[I_HPOS, j]
    if p < 0:
        return
    last = ctr[C_HSIZE] - 1
    I[I_HPOS, j] = -1
    ctr[C_HSIZE] = last
    if p != last:
        moved = I[I_HID, last]
        F[F_HKEY, p] = F[F_HKEY, last]
        I[I_HID, p] = moved
        I[I_HPOS, moved] = p
        _sift_up(F, I, p)
        _sift_down(F, I, I[I_HPOS, moved], last)
