"""Monotone priority queue of event times keyed by interface index (numba): a radix heap.

Event times never precede the current time, which is what a radix heap needs
(Ahuja, Mehlhorn, Orlin and Tarjan, J. ACM 37 (1990) 213). Keys are
non-negative doubles, ordered like the unsigned integers of their bits, ``last``
is the last minimum taken, and bucket 0 holds the keys equal to ``last``. Taking
the minimum empties the lowest non-empty bucket into lower ones, so every
operation is O(1) amortized. Ties in time go to the smaller interface index.
``F[F_HKEY, j]``: the time of interface ``j``; ``ctr[C_LAST]``: bits of
``last``; ``ctr[C_HSIZE]``: interfaces with a pending event; a mask with bit
``b`` set where bucket ``b`` is not empty, so the lowest non-empty bucket is a
trailing-zero count.

The lists have a bucket per bit: ``b = bit_length(bits(key) XOR bits(last))``
(keys below 2^63 never reach bucket 64), and an entry falls at most 64 times;
their mask is ``ctr[C_MASK]``.
The blocks have a bucket per value of a digit of ``HEAP_DIGIT`` = 6 bits
(:func:`_bucket`): a key whose highest digit that differs from ``last``'s is
digit ``d``, with value ``v`` there, is in bucket ``1 + 64 d + v``. A bucket's
keys agree with ``last`` above digit ``d`` and have ``v`` at ``d``, so the
buckets are in the order of their keys, and an entry falls at least a digit
each time it moves, 11 times at most. Replayed on the queue operations of a
white channel of 10^6 layers, a radix heap of such buckets moves 4.6 entries an
event, one of a bucket per bit 11.6; each move reads the entry's ``F[F_HKEY]``,
a cache miss at that size.

Two ways to keep the buckets, chosen by ``ctr[C_HKIND]`` (the front end sets it
from the layer count, :func:`._layout.uses_blocks`); both pop the same
sequence, so results do not depend on which.

**Lists** (``C_HKIND = 0``, below ``HEAP_BLOCKS_FROM`` layers): doubly linked
lists through the interfaces, ``I[I_HPOS, j]`` the bucket of ``j`` or -1 if it
has no pending event, ``I[I_HID, j]`` / ``I[I_HPREV, j]`` the next and previous
entry, ``ctr[C_BUCKET + b]`` the first entry of bucket ``b`` (-1 if empty).
Inserting, moving and removing are O(1). Fastest while the state is in cache.

**Blocks** (``C_HKIND = 1``): buckets are chains of blocks of ``B`` entries
``(key bits, interface)``, so emptying a bucket streams through memory: the
interfaces' loads are independent and overlap, where a list made each a cache
miss waiting on the one before (at 10^6 layers most of the run time). Entries
are never searched for: ``F[F_HKEY, j]`` is ``inf`` when ``j`` has no pending
event, and an entry counts only while its key is that time. Moving or removing
an interface leaves its old entry behind, dropped when its bucket is next
emptied or scanned; if the blocks run low, every bucket is compacted to its
live entries, one per interface. The blocks live in ``ctr`` from
``ctr[C_POOL]`` (after the plug bitmap), ``BLK`` words each: next block of the
chain (-1: last), entries used, ``B`` keys, ``B`` interfaces. Block ``b`` below
``N_BLOCK_BUCKETS`` is bucket ``b``'s own, the last of its chain, never freed (so
a bucket of a few entries takes no block from the pool); ``ctr[C_BHEAD + b]`` is
the first block of the chain, where new entries go; the mask is the
``N_MASK_WORDS`` words from ``ctr[C_BMASK]``. ``C_FREE``, ``C_BUMP``, ``C_AVAIL``:
the free-block list, the first block never used, the blocks available;
``C_COMPACT``: compactions so far. Indices into the blocks are unsigned
(``U``): numba then skips its negative-index wraparound, which cost the block
queue half its speed at 10^6 layers.

**The front** (blocks only): the next ``C_FK`` = 4 pending entries, taken out of
the blocks and kept sorted by (key, interface) in ``ctr`` (``C_FRONT``: keys, then
interfaces; ``C_FN`` held). Every entry in the front pops before every entry in the
blocks, so the pop sequence is the same; ``F[F_HKEY, j]`` is minus the time while
``j`` is in the front (so its entries in the blocks are dead). It is there so that
the events after the next are known: the solver asks for their cache lines ahead
(:func:`._run.prefetch_ahead`). A new time goes to the front when it pops before
the front's last entry, or when its key is below ``last`` (which the blocks cannot
take: ``last`` is the key of the last entry moved to the front, which may not have
popped yet); a front grown past ``C_FK`` gives its last entry back to the blocks
where its key allows, and one that reaches ``C_FCAP`` entries first lowers
``last`` (:func:`_relast`).
"""

import numpy as np
from numba.core import types
from numba.cpython.unsafe.numbers import leading_zeros, trailing_zeros, viewer

from ._layout import (C_AVAIL, C_BHEAD, C_BMASK, C_BUCKET, C_BUMP, C_COMPACT, C_FCAP, C_FK,
                      C_FN, C_FREE, C_FRONT, C_HKIND, C_HSIZE, C_LAST, C_MASK, C_PLUGMAP,
                      C_POOL, F_HKEY, FRONT_MAX, HEAP_B, HEAP_BLK, HEAP_DIGIT, I_HID, I_HPOS,
                      I_HPREV, N_BLOCK_BUCKETS, N_BUCKETS, N_MASK_WORDS)
from ...jit import jit, jit_inline

U = np.uint64  # array index without the negative-index wraparound (all are >= 0)
B = HEAP_B
BLK = HEAP_BLK
NO_KEY = -1  # key of a dropped entry (live keys are >= 0)
FRONT_K = 4  # the front is filled to the next event and the three after it
FRONT_CAP = 24  # entries the front may hold before it lowers the blocks' ``last``


@jit_inline
def key_bits(x):
    """The bits of a float64 as an int64 (order-preserving for non-negative keys)."""
    return viewer(x, types.int64)


@jit_inline
def bit_length(x):
    """Number of significant bits of a non-negative int64 (0 for 0)."""
    return 64 - leading_zeros(x)


# ---- lists

@jit_inline
def _push(I, ctr, j, b):
    """Put ``j`` first in bucket ``b``'s list; the bucket's bit in the mask is the
    caller's to set."""
    head = ctr[C_BUCKET + b]
    I[I_HID, j] = head
    I[I_HPREV, j] = -1
    if head >= 0:
        I[I_HPREV, head] = j
    ctr[C_BUCKET + b] = j
    I[I_HPOS, j] = b


@jit_inline
def _link(I, ctr, j, b):
    _push(I, ctr, j, b)
    ctr[C_MASK] |= np.int64(1) << b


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
def _l_clear(I, ctr, n):
    """Empty queue for interfaces ``0..n``, last minimum 0."""
    for b in range(N_BUCKETS):
        ctr[C_BUCKET + b] = -1
    ctr[C_MASK] = 0
    for j in range(n + 1):
        I[I_HPOS, j] = -1
    ctr[C_HSIZE] = 0
    ctr[C_LAST] = 0


@jit_inline
def _l_set(F, I, ctr, j, t):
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
def _l_fill(F, I, ctr, n):
    """Queue every interface whose ``F[F_HKEY]`` is finite, into an empty queue, in the
    order and buckets of one :func:`_l_set` each (so the same lists): with the mask and
    the count kept in registers, not read back from ``ctr`` for every entry."""
    last = ctr[C_LAST]
    mask = np.int64(0)
    count = 0
    for j in range(n + 1):
        t = F[F_HKEY, j]
        if t < np.inf:
            b = bit_length(key_bits(t) ^ last)
            _push(I, ctr, j, b)
            mask |= np.int64(1) << b
            count += 1
    ctr[C_MASK] |= mask
    ctr[C_HSIZE] += count


@jit_inline
def _l_remove(I, ctr, j):
    """Remove interface ``j`` if it has a pending event."""
    if I[I_HPOS, j] >= 0:
        _unlink(I, ctr, j)
        ctr[C_HSIZE] -= 1


@jit_inline
def _l_min(F, I, ctr):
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


# ---- blocks

@jit_inline
def _bucket(key, ref):
    """The block queue's bucket of ``key`` against ``ref`` (``last``, not above ``key``):
    0 if they are equal, else ``1 + 64 d + v``, ``d`` the highest digit where they
    differ and ``v`` the key's value there."""
    x = key ^ ref
    if x == 0:
        return np.int64(0)
    d = (bit_length(x) - 1) // HEAP_DIGIT
    return 1 + (d << HEAP_DIGIT) + ((key >> (d * HEAP_DIGIT)) & ((1 << HEAP_DIGIT) - 1))


@jit_inline
def _mark(ctr, b):
    """Bucket ``b`` of the blocks is not empty."""
    ctr[U(C_BMASK + (b >> 6))] |= np.int64(1) << (b & 63)


@jit_inline
def _unmark(ctr, b):
    """Bucket ``b`` of the blocks is empty."""
    ctr[U(C_BMASK + (b >> 6))] &= ~(np.int64(1) << (b & 63))


@jit_inline
def _marked(ctr, b):
    return (ctr[U(C_BMASK + (b >> 6))] >> (b & 63)) & 1 != 0


@jit_inline
def _lowest(ctr):
    """The lowest non-empty bucket of the blocks, -1 if all are empty."""
    for w in range(N_MASK_WORDS):
        x = ctr[C_BMASK + w]
        if x != 0:
            return (w << 6) + trailing_zeros(x)
    return -1


@jit_inline
def _pool(ctr):
    return ctr[C_POOL]


@jit_inline
def _free(ctr, blk):
    ctr[U(_pool(ctr) + blk * BLK)] = ctr[C_FREE]
    ctr[C_FREE] = blk
    ctr[C_AVAIL] += 1


@jit_inline
def _alloc(ctr):
    """A block taken from the free list, or one never used (the caller made sure one
    is available)."""
    blk = ctr[C_FREE]
    if blk >= 0:
        ctr[C_FREE] = ctr[U(_pool(ctr) + blk * BLK)]
    else:
        blk = ctr[C_BUMP]
        ctr[C_BUMP] = blk + 1
    ctr[C_AVAIL] -= 1
    return blk


@jit_inline
def _place(ctr, pool, b, key, j):
    """Append ``(key, j)`` to bucket ``b``'s chain, taking a new block if its first is
    full (the caller sets the bucket's bit of the mask)."""
    h = ctr[U(C_BHEAD + b)]
    c = ctr[U(pool + h * BLK + 1)]
    if c == B:
        nb = _alloc(ctr)
        ctr[U(pool + nb * BLK)] = h
        ctr[U(C_BHEAD + b)] = nb
        h = nb
        c = 0
    base = pool + h * BLK
    ctr[U(base + 2 + c)] = key
    ctr[U(base + 2 + B + c)] = j
    ctr[U(base + 1)] = c + 1


@jit_inline
def _put(ctr, b, key, j):
    """Append ``(key, j)`` to bucket ``b``."""
    _place(ctr, _pool(ctr), b, key, j)
    _mark(ctr, b)


@jit_inline
def _empty(ctr, b):
    """Bucket ``b`` emptied: its blocks but its own back to the pool."""
    pool = _pool(ctr)
    blk = ctr[U(C_BHEAD + b)]
    while blk != b:
        nxt = ctr[U(pool + blk * BLK)]
        _free(ctr, blk)
        blk = nxt
    ctr[U(C_BHEAD + b)] = b
    ctr[U(pool + b * BLK + 1)] = 0
    _unmark(ctr, b)


@jit
def _compact(F, ctr):
    """Keep only the live entries of every bucket, one per interface (when the blocks
    run low; the blocks then hold at most N + 1 entries). Each chain is rewritten in
    place, a write position following the read position."""
    pool = _pool(ctr)
    ctr[C_COMPACT] += 1
    for b in range(N_BLOCK_BUCKETS):
        wblk = ctr[U(C_BHEAD + b)]
        wc = 0
        rblk = wblk
        while rblk >= 0:
            rbase = pool + rblk * BLK
            for i in range(ctr[U(rbase + 1)]):
                key = ctr[U(rbase + 2 + i)]
                j = ctr[U(rbase + 2 + B + i)]
                if key >= 0 and key_bits(F[F_HKEY, j]) == key:
                    F[F_HKEY, j] = -F[F_HKEY, j]  # kept: a second entry of j fails the test
                    if wc == B:
                        ctr[U(pool + wblk * BLK + 1)] = B
                        wblk = ctr[U(pool + wblk * BLK)]
                        wc = 0
                    ctr[U(pool + wblk * BLK + 2 + wc)] = key
                    ctr[U(pool + wblk * BLK + 2 + B + wc)] = j
                    wc += 1
            rblk = ctr[U(rbase)]
        # the write block ends the live part; the blocks after it go back, but the
        # bucket's own, which stays last (empty unless it is the write block)
        ctr[U(pool + wblk * BLK + 1)] = wc
        blk = ctr[U(pool + wblk * BLK)]
        while blk >= 0:
            nxt = ctr[U(pool + blk * BLK)]
            if blk == b:
                ctr[U(pool + b * BLK + 1)] = 0
            else:
                _free(ctr, blk)
            blk = nxt
        if wblk != b:
            ctr[U(pool + wblk * BLK)] = b
        if wc == 0:  # nothing kept (the write block is still the first)
            if wblk != b:
                _free(ctr, wblk)
            ctr[U(C_BHEAD + b)] = b
            _unmark(ctr, b)
    for b in range(N_BLOCK_BUCKETS):  # the kept interfaces' times back
        blk = ctr[U(C_BHEAD + b)]
        while blk >= 0:
            base = pool + blk * BLK
            for i in range(ctr[U(base + 1)]):
                j = ctr[U(base + 2 + B + i)]
                F[F_HKEY, j] = -F[F_HKEY, j]
            blk = ctr[U(base)]


@jit_inline
def _b_clear(ctr, n):
    """Empty queue for interfaces ``0..n``, last minimum 0 (the times are the caller's)."""
    ctr[C_POOL] = C_PLUGMAP + n // 64 + 1
    pool = ctr[C_POOL]
    for b in range(N_BLOCK_BUCKETS):
        ctr[U(C_BHEAD + b)] = b
        ctr[U(pool + b * BLK)] = -1
        ctr[U(pool + b * BLK + 1)] = 0
    for w in range(N_MASK_WORDS):
        ctr[C_BMASK + w] = 0
    ctr[C_HSIZE] = 0
    ctr[C_LAST] = 0
    ctr[C_FREE] = -1
    ctr[C_BUMP] = N_BLOCK_BUCKETS
    ctr[C_AVAIL] = (ctr.shape[0] - pool) // BLK - N_BLOCK_BUCKETS
    ctr[C_FN] = 0
    ctr[C_FK] = FRONT_K
    ctr[C_FCAP] = FRONT_CAP


@jit_inline
def _h_put(F, ctr, bits, j):
    """Put interface ``j`` in the blocks with key ``bits`` (not below ``last``)."""
    F[F_HKEY, j] = viewer(bits, types.float64)
    if ctr[C_AVAIL] <= 1:  # rare; checked once here, not for every entry moved
        _compact(F, ctr)
    _put(ctr, _bucket(bits, ctr[C_LAST]), bits, j)


@jit
def _pull_down(F, ctr):
    """Bucket 0 is empty: take the smallest live key of the lowest non-empty bucket as
    the new ``last`` and move that bucket's live entries to lower buckets.

    Called, not inlined: its code (the multi-word mask, the digit buckets) would
    otherwise be copied into each of the solver's queue calls, and slow the list
    queue's events, which never run it."""
    if ctr[C_AVAIL] <= N_BLOCK_BUCKETS:  # the moves take a block at most per bucket
        _compact(F, ctr)
    b = _lowest(ctr)
    if b < 0:
        return
    pool = _pool(ctr)
    best = np.iinfo(np.int64).max
    blk = ctr[U(C_BHEAD + b)]
    while blk >= 0:  # live entries and their minimum; dead ones marked
        base = pool + blk * BLK
        for i in range(ctr[U(base + 1)]):
            key = ctr[U(base + 2 + i)]
            if key >= 0 and key_bits(F[F_HKEY, U(ctr[U(base + 2 + B + i)])]) == key:
                best = min(best, key)
            else:
                ctr[U(base + 2 + i)] = NO_KEY
        blk = ctr[U(base)]
    if best == np.iinfo(np.int64).max:
        _empty(ctr, b)
        return
    ctr[C_LAST] = best
    _spill(ctr, pool, b, best)


@jit_inline
def _spill(ctr, pool, b, ref):
    """Move bucket ``b``'s entries (all but those marked ``NO_KEY``) to the buckets their
    keys take against ``ref``, and empty it."""
    _unmark(ctr, b)  # before the moves: none comes back to ``b``
    blk = ctr[U(C_BHEAD + b)]
    while blk >= 0:
        base = pool + blk * BLK
        nxt = ctr[U(base)]
        for i in range(ctr[U(base + 1)]):
            key = ctr[U(base + 2 + i)]
            if key >= 0:
                to = _bucket(key, ref)
                _place(ctr, pool, to, key, ctr[U(base + 2 + B + i)])
                _mark(ctr, to)
        if blk != b:  # read: back to the pool, where the moves can take it
            _free(ctr, blk)
        blk = nxt
    ctr[U(C_BHEAD + b)] = b
    ctr[U(pool + b * BLK + 1)] = 0


@jit_inline
def _h_min(F, ctr):
    """``(time, interface)`` of the earliest entry in the blocks; ``(inf, -1)`` if none."""
    pool = _pool(ctr)
    while ctr[C_HSIZE] > ctr[C_FN]:
        if ctr[C_BMASK] & 1 == 0:
            _pull_down(F, ctr)
            continue
        last = ctr[C_LAST]
        best = -1
        blk = ctr[C_BHEAD]
        while blk >= 0:
            base = pool + blk * BLK
            for i in range(ctr[U(base + 1)]):
                j = ctr[U(base + 2 + B + i)]
                if (ctr[U(base + 2 + i)] == last and key_bits(F[F_HKEY, U(j)]) == last
                        and (best < 0 or j < best)):
                    best = j
            blk = ctr[U(base)]
        if best >= 0:
            return F[F_HKEY, best], best
        _empty(ctr, 0)
    return np.inf, -1


# ---- the block queue's front

@jit
def _relast(F, ctr, low):
    """Lower ``last`` to ``low`` (no key in the blocks is below it). Let ``D`` be the
    highest digit where ``low`` and ``last`` differ, and ``u`` the digit ``D`` of
    ``last``. Keys of the buckets below digit ``D`` (0 to ``64 D``) agree with ``last``
    from digit ``D`` up, so against ``low`` they all fall in bucket ``1 + 64 D + u``
    (empty: its keys would differ from ``last`` at ``D`` with ``last``'s value there),
    dead ones too; the buckets from digit ``D`` up keep theirs (their keys differ from
    ``low`` where they differ from ``last``, at the same value). For a front full of
    keys below ``last``: never seen in a run, but kept exact."""
    if ctr[C_AVAIL] <= 2 * N_BLOCK_BUCKETS:  # the moves take a block at most per bucket
        _compact(F, ctr)
    pool = _pool(ctr)
    top = ((bit_length(low ^ ctr[C_LAST]) - 1) // HEAP_DIGIT) << HEAP_DIGIT
    for b in range(top + 1):
        if _marked(ctr, b):
            _spill(ctr, pool, b, low)
    ctr[C_LAST] = low


@jit_inline
def _f_before(k1, j1, k2, j2):
    """Whether entry ``(k1, j1)`` pops before ``(k2, j2)``: by key, ties to the smaller
    interface."""
    return k1 < k2 or (k1 == k2 and j1 < j2)


@jit_inline
def _f_insert(F, ctr, key, j):
    """Put ``(key, j)`` in the front at its place (room is the caller's); ``F[F_HKEY, j]``
    becomes minus the time, which marks ``j`` as in the front and kills its entries in
    the blocks."""
    i = ctr[C_FN]
    while i > 0 and _f_before(key, j, ctr[U(C_FRONT + i - 1)],
                              ctr[U(C_FRONT + FRONT_MAX + i - 1)]):
        ctr[U(C_FRONT + i)] = ctr[U(C_FRONT + i - 1)]
        ctr[U(C_FRONT + FRONT_MAX + i)] = ctr[U(C_FRONT + FRONT_MAX + i - 1)]
        i -= 1
    ctr[U(C_FRONT + i)] = key
    ctr[U(C_FRONT + FRONT_MAX + i)] = j
    ctr[C_FN] += 1
    F[F_HKEY, j] = -viewer(key, types.float64)


@jit_inline
def _f_delete(ctr, j):
    """Take interface ``j`` out of the front (it is there)."""
    fn = ctr[C_FN]
    i = 0
    while ctr[U(C_FRONT + FRONT_MAX + i)] != j:
        i += 1
    for k in range(i, fn - 1):
        ctr[U(C_FRONT + k)] = ctr[U(C_FRONT + k + 1)]
        ctr[U(C_FRONT + FRONT_MAX + k)] = ctr[U(C_FRONT + FRONT_MAX + k + 1)]
    ctr[C_FN] = fn - 1


@jit_inline
def _b_remove(F, ctr, j):
    """Remove interface ``j`` if it has a pending event."""
    h = F[F_HKEY, j]
    if key_bits(h) < 0:  # in the front
        _f_delete(ctr, j)
    elif h == np.inf:
        return
    F[F_HKEY, j] = np.inf
    ctr[C_HSIZE] -= 1


@jit_inline
def _b_set(F, ctr, j, t):
    """Insert interface ``j`` with time ``t`` (not before the last event taken), or move it.

    It goes to the front if it pops before the front's last entry or its key is below
    ``last`` (the blocks cannot take it), else to the blocks. A front grown past
    ``C_FK`` entries gives its last back to the blocks, where that key allows; one that
    has reached ``C_FCAP`` lowers ``last`` so that it does."""
    bits = key_bits(t)
    old = F[F_HKEY, j]
    if old == t:
        return
    if key_bits(old) < 0:  # in the front
        if key_bits(-old) == bits:
            return
        _f_delete(ctr, j)
    elif old == np.inf:
        ctr[C_HSIZE] += 1
    fn = ctr[C_FN]
    last = ctr[C_LAST]
    if bits < last or (fn > 0 and _f_before(bits, j, ctr[U(C_FRONT + fn - 1)],
                                            ctr[U(C_FRONT + FRONT_MAX + fn - 1)])):
        _f_insert(F, ctr, bits, j)
        fn += 1
        if fn > ctr[C_FK]:
            key = ctr[U(C_FRONT + fn - 1)]
            if key < last and fn >= ctr[C_FCAP]:
                _relast(F, ctr, key)
            if key >= ctr[C_LAST]:
                ctr[C_FN] = fn - 1
                _h_put(F, ctr, key, ctr[U(C_FRONT + FRONT_MAX + fn - 1)])
    else:
        _h_put(F, ctr, bits, j)


@jit_inline
def _b_min(F, ctr):
    """``(time, interface)`` of the earliest pending event; ``(inf, -1)`` if none. The
    front is first filled to ``C_FK`` entries from the blocks (each of their minima
    pops after every entry already in the front, so it goes last)."""
    while ctr[C_FN] < ctr[C_FK] and ctr[C_HSIZE] > ctr[C_FN]:
        t, j = _h_min(F, ctr)
        _f_insert(F, ctr, key_bits(t), j)
    if ctr[C_FN] == 0:
        return np.inf, -1
    return viewer(ctr[C_FRONT], types.float64), ctr[C_FRONT + FRONT_MAX]


@jit_inline
def front(ctr, i):
    """Interface of the front's entry ``i`` (block queue), -1 past its end: the events
    after the next, for prefetching."""
    return ctr[U(C_FRONT + FRONT_MAX + i)] if i < ctr[C_FN] else -1


# ---- the queue

@jit_inline
def heap_clear(F, I, ctr, n):
    """Empty queue for interfaces ``0..n``, last minimum 0 (of the kind in ``C_HKIND``);
    every time ``F[F_HKEY]`` is ``inf`` (the blocks read it as "nothing pending")."""
    for j in range(n + 1):
        F[F_HKEY, j] = np.inf
    if ctr[C_HKIND] == 1:
        _b_clear(ctr, n)
    else:
        _l_clear(I, ctr, n)


@jit_inline
def heap_fill(F, I, ctr, n):
    """Queue every interface ``j`` in ``0..n`` whose ``F[F_HKEY, j]`` is finite, that
    time its key, into the empty queue (``C_LAST`` set to at most the earliest); in
    the order of ``j``, as one :func:`heap_set` each would."""
    if ctr[C_HKIND] == 1:
        for j in range(n + 1):
            t = F[F_HKEY, j]
            if t < np.inf:
                F[F_HKEY, j] = np.inf  # not queued yet
                _b_set(F, ctr, j, t)
    else:
        _l_fill(F, I, ctr, n)


@jit_inline
def heap_set(F, I, ctr, j, t):
    """Insert interface ``j`` with time ``t`` (not before the last minimum), or move it."""
    if ctr[C_HKIND] == 1:
        _b_set(F, ctr, j, t)
    else:
        _l_set(F, I, ctr, j, t)


@jit_inline
def heap_remove(F, I, ctr, j):
    """Remove interface ``j`` if it has a pending event."""
    if ctr[C_HKIND] == 1:
        _b_remove(F, ctr, j)
    else:
        _l_remove(I, ctr, j)


@jit_inline
def heap_min(F, I, ctr):
    """``(time, interface)`` of the earliest pending event; ``(inf, -1)`` if none."""
    if ctr[C_HKIND] == 1:
        return _b_min(F, ctr)
    return _l_min(F, I, ctr)


@jit
def heap_min_call(F, I, ctr):
    """:func:`heap_min`, not inlined: for the diagnostics' check after each event, where
    a second inlined copy of both queue kinds cost 11 s of compilation. Measured, this
    call changed no event rate; calls inside the inlined processing of an event did
    (the plate paths' queue removals as calls: 10% slower on a rough channel)."""
    return heap_min(F, I, ctr)
