"""Monotone priority queue of event times keyed by interface index (numba): a radix heap.

Event times never precede the current time, which is what a radix heap needs
(Ahuja, Mehlhorn, Orlin and Tarjan, J. ACM 37 (1990) 213). Keys are
non-negative doubles, ordered like the unsigned integers of their bits. An
entry lives in bucket ``b = bit_length(bits(key) XOR bits(last))``, ``last``
the last minimum taken; bucket 0 holds the keys equal to ``last``. Inserting,
moving and removing an entry are O(1) (doubly linked lists); taking the
minimum empties the lowest non-empty bucket into lower ones, and each entry
falls at most 64 times, so every operation is O(1) amortized.

Per interface ``j``: ``F[F_HKEY, j]`` its time, ``I[I_HPOS, j]`` its bucket or
-1 if it has no pending event, ``I[I_HID, j]`` / ``I[I_HPREV, j]`` the next and
previous entry of its bucket. ``ctr[C_BUCKET + b]``: first entry of bucket
``b`` (-1 if empty); ``ctr[C_MASK]``: bit ``b`` set where bucket ``b`` is not
empty (keys below 2^63 never reach bucket 64), so the lowest non-empty bucket is
one trailing-zero count; ``ctr[C_LAST]``: bits of ``last``; ``ctr[C_HSIZE]``:
entries. Ties in time go to the smaller interface index.
"""

import numpy as np
from numba.core import types
from numba.cpython.unsafe.numbers import leading_zeros, trailing_zeros, viewer

from ._layout import (C_BUCKET, C_HSIZE, C_LAST, C_MASK, F_HKEY, I_HID, I_HPOS, I_HPREV)
from .._jit import jit_inline

N_BUCKETS = 65


@jit_inline
def key_bits(x):
    """The bits of a float64 as an int64 (order-preserving for non-negative keys)."""
    return viewer(x, types.int64)


@jit_inline
def bit_length(x):
    """Number of significant bits of a non-negative int64 (0 for 0)."""
    return 64 - leading_zeros(x)


@jit_inline
def _link(I, ctr, j, b):
    head = ctr[C_BUCKET + b]
    I[I_HID, j] = head
    I[I_HPREV, j] = -1
    if head >= 0:
        I[I_HPREV, head] = j
    ctr[C_BUCKET + b] = j
    ctr[C_MASK] |= np.int64(1) << b
    I[I_HPOS, j] = b


@jit_inline
def _unlink(I, ctr, j):
    b = I[I_HPOS, j]
    nxt = I[I_HID, j]
    prv = I[I_HPREV, j]
    if prv >= 0:
        I[I_HID, prv] = nxt
    else:
        ctr[C_BUCKET + b] = nxt
        if nxt < 0:
            ctr[C_MASK] &= ~(np.int64(1) << b)
    if nxt >= 0:
        I[I_HPREV, nxt] = prv
    I[I_HPOS, j] = -1


@jit_inline
def heap_clear(I, ctr, n):
    """Empty queue for interfaces ``0..n``, last minimum 0."""
    for b in range(N_BUCKETS):
        ctr[C_BUCKET + b] = -1
    ctr[C_MASK] = 0
    for j in range(n + 1):
        I[I_HPOS, j] = -1
    ctr[C_HSIZE] = 0
    ctr[C_LAST] = 0


@jit_inline
def heap_set(F, I, ctr, j, t):
    """Insert interface ``j`` with time ``t`` (not before the last minimum), or move it."""
    if I[I_HPOS, j] >= 0:
        _unlink(I, ctr, j)
    else:
        ctr[C_HSIZE] += 1
    bits = key_bits(t)
    if bits < ctr[C_LAST]:  # never by construction (event times are >= now); a guard
        bits = ctr[C_LAST]
        t = viewer(bits, types.float64)
    F[F_HKEY, j] = t
    _link(I, ctr, j, bit_length(bits ^ ctr[C_LAST]))


@jit_inline
def heap_remove(I, ctr, j):
    """Remove interface ``j`` if it has a pending event."""
    if I[I_HPOS, j] >= 0:
        _unlink(I, ctr, j)
        ctr[C_HSIZE] -= 1


@jit_inline
def heap_min(F, I, ctr):
    """``(time, interface)`` of the earliest pending event; ``(inf, -1)`` if none."""
    if ctr[C_HSIZE] == 0:
        return np.inf, -1
    if ctr[C_BUCKET] < 0:
        b = trailing_zeros(ctr[C_MASK])  # the lowest non-empty bucket
        j = ctr[C_BUCKET + b]
        best = key_bits(F[F_HKEY, j])
        while j >= 0:
            best = min(best, key_bits(F[F_HKEY, j]))
            j = I[I_HID, j]
        ctr[C_LAST] = best
        j = ctr[C_BUCKET + b]
        ctr[C_BUCKET + b] = -1
        ctr[C_MASK] &= ~(np.int64(1) << b)
        while j >= 0:
            nxt = I[I_HID, j]
            _link(I, ctr, j, bit_length(key_bits(F[F_HKEY, j]) ^ best))
            j = nxt
    j = ctr[C_BUCKET]
    best = j
    while j >= 0:
        best = min(best, j)
        j = I[I_HID, j]
    return F[F_HKEY, best], best
