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
def _sift_up(F, I, p):
    # "hole" moves: the entry at p is written once, at its final position
    kp = F[F_HKEY, p]
    ip = I[I_HID, p]
    while p > 0:
        parent = (p - 1) >> 2
        kq = F[F_HKEY, parent]
        iq = I[I_HID, parent]
        if (kp < kq) | ((kp == kq) & (ip < iq)):
            F[F_HKEY, p] = kq
            I[I_HID, p] = iq
            I[I_HPOS, iq] = p
            p = parent
        else:
            break
    F[F_HKEY, p] = kp
    I[I_HID, p] = ip
    I[I_HPOS, ip] = p


@jit_inline
def _sift_down(F, I, p, size):
    # branch-free choice of the smallest child (the comparisons are unpredictable)
    kp = F[F_HKEY, p]
    ip = I[I_HID, p]
    while True:
        c = 4 * p + 1
        if c >= size:
            break
        best = c
        kb = F[F_HKEY, c]
        ib = I[I_HID, c]
        last = min(c + 4, size)
        for q in range(c + 1, last):
            kq = F[F_HKEY, q]
            iq = I[I_HID, q]
            better = (kq < kb) | ((kq == kb) & (iq < ib))
            best = q if better else best
            kb = kq if better else kb
            ib = iq if better else ib
        if (kb < kp) | ((kb == kp) & (ib < ip)):
            F[F_HKEY, p] = kb
            I[I_HID, p] = ib
            I[I_HPOS, ib] = p
            p = best
        else:
            break
    F[F_HKEY, p] = kp
    I[I_HID, p] = ip
    I[I_HPOS, ip] = p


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
