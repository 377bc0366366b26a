"""Memory layout of the exact solver's state (shared by its numba modules).

One member's state lives in two arrays of ``N + 1`` columns, indexed by row
constants, plus a small counter array, so the compiled functions pass a few
borrowed arrays and never build tuples of arrays (which would cost reference
counting on every call).

``F`` (float64, rows ``F_*``): per cluster start ``a``, velocity ``V`` at time
``T0``, constant acceleration ``A``, mass ``M``; ``HKEY[j]``: event time of
interface ``j`` (see :mod:`._heap`);
``TSPLIT[j]``: last time interface ``j`` gave way (split, cross or release).
``I`` (int32, rows ``I_*``): ``CEND[a]`` / ``CSTART[b]`` (last layer of the
cluster starting at ``a`` / first layer of the cluster ending at ``b``, -1
elsewhere), ``S[j]`` sliding direction at interface ``j``, ``STACK`` (work
stack of the onset rule), ``JOINS`` (interfaces joined at the current event
time); below ``HEAP_BLOCKS_FROM`` layers also ``HID`` / ``HPOS`` / ``HPREV``,
the event queue's lists (:mod:`._heap`).

``ctr`` (int64, ``C_*``): counters, flags and the resume point of a batch,
then from ``C_PLUGMAP`` a bitmap of the plugs: bit ``a % 64`` of word
``C_PLUGMAP + a // 64`` is set where a cluster of two layers or more starts at
layer ``a`` (so a record visits the plugs, not every cluster); then the event
queue's blocks (:mod:`._heap`) from ``HEAP_BLOCKS_FROM`` layers,
``HEAP_BLK`` words each. The block queue keeps its next few entries apart, sorted, in
``C_FN`` .. ``C_FRONT + 2 * FRONT_MAX`` (its front), and its bucket heads and mask in
``C_BHEAD`` .. ``C_PLUGMAP``.
That is 6*8 + 8*4 = 80 bytes per layer and 1/8 for the bitmap below
``HEAP_BLOCKS_FROM`` layers; from there 6*8 + 5*4 = 68, 1/8 and 20 for the
queue's blocks (1.25 entries of 16 bytes per interface), plus 0.75 MB whatever the
layer count (every bucket's own block and as many spare, :func:`heap_blocks`).
"""


F_V, F_A, F_T0, F_M, F_HKEY, F_TSPLIT = 0, 1, 2, 3, 4, 5
N_F = 6
I_CEND, I_CSTART, I_S, I_STACK, I_JOINS, I_HID, I_HPOS, I_HPREV = 0, 1, 2, 3, 4, 5, 6, 7
N_I = 8  # rows with the list queue; the block queue uses the first 5

(C_CLUSTERS, C_PLUGS, C_AMBIG, C_EVENTS, C_STUCK_A, C_STUCK_B, C_LOGN, C_STATUS, C_KOUT,
 C_DIAGN, C_HSIZE, C_ROW, C_PHASE, C_RESULT, C_BUDGET, C_LAST) = range(16)
C_BUCKET = 16  # 65 bucket heads of the list queue's radix heap follow
C_MASK = C_BUCKET + 65  # bit b set: bucket b of the list queue is not empty
C_REC = C_BUCKET + 66  # events of the member when its last output was recorded
C_POOL, C_FREE, C_BUMP, C_AVAIL, C_COMPACT, C_HKIND = range(C_BUCKET + 67, C_BUCKET + 73)
C_TEV = C_BUCKET + 73  # bits of the time of the member's last event (0 at its set-up)
# the block queue's front (:mod:`._heap`): entries held, entries it is filled to, entries
# it may hold; then FRONT_MAX keys and FRONT_MAX interfaces
C_FN, C_FK, C_FCAP = C_BUCKET + 74, C_BUCKET + 75, C_BUCKET + 76
FRONT_MAX = 32
C_FRONT = C_BUCKET + 77
#: bits of a key's digit in the block queue's buckets (:mod:`._heap`), and its buckets:
#: bucket 0, then 64 values for each of the 11 digits of a 64-bit key. Side by side, ns an
#: event on one white channel, 3 rounds, a bucket per bit / digits of 4 / 6 / 8 bits:
#: 600-665 / 522-677 / 522-556 / 505-540 at 10^7 layers, 461-499 / 399-455 / 384-471 /
#: 390-410 at 3x10^6; at 4x10^4, 275-284 / 281-285 / 277-282 / 297-311 (8 bits' 2049
#: buckets crowd the caches there)
HEAP_DIGIT = 6
N_BLOCK_BUCKETS = 1 + -(-64 // HEAP_DIGIT) * (1 << HEAP_DIGIT)
N_MASK_WORDS = -(-N_BLOCK_BUCKETS // 64)
# the block queue's bucket heads and mask (bit b % 64 of word C_BMASK + b // 64: bucket b
# not empty), after the counters an event of the list queue reads, which stay in a few
# cache lines
C_BHEAD = C_FRONT + 2 * FRONT_MAX
C_BMASK = C_BHEAD + N_BLOCK_BUCKETS
C_PLUGMAP = C_BMASK + N_MASK_WORDS  # the plug bitmap, ``N // 64 + 1`` words, then the queue
N_CTR = C_PLUGMAP  # counters before the bitmap

N_BUCKETS = 65  # of the list queue's radix heap (one per bit)
#: layers from which the event queue keeps its buckets in blocks, with the front, not
#: lists: below it the lists are as fast or faster, above it the blocks, which stream
#: through memory where a list costs a cache miss per entry (README, "The exact solver")
HEAP_BLOCKS_FROM = 1 << 15
HEAP_B = 32  # entries per block of the event queue
HEAP_BLK = 2 + 2 * HEAP_B  # words per block: next block, entries used, keys, interfaces


def heap_blocks(n):
    """Blocks of the event queue for ``n`` layers: 1.25 entries per interface, a
    part-filled block per bucket, and as many again kept free for emptying a bucket
    into lower ones. A compaction leaves at most one entry per interface, so at least
    N/4 entries are free after one: it costs at most 5 entries visited per entry
    placed, amortized (none at 10^6 layers of a white channel)."""
    return (5 * (n + 1)) // (4 * HEAP_B) + 2 * N_BLOCK_BUCKETS + 4


def uses_blocks(n):
    """Whether the event queue of ``n`` layers keeps its buckets in blocks."""
    return n >= HEAP_BLOCKS_FROM


def i_rows(n):
    """Rows of ``I`` for ``n`` layers."""
    return 5 if uses_blocks(n) else N_I


def ctr_size(n, blocks=None):
    """Length of ``ctr`` for ``n`` layers (counters, the plug bitmap, the queue's blocks;
    ``blocks``: whether the queue keeps blocks, by default :func:`uses_blocks`)."""
    blocks = uses_blocks(n) if blocks is None else blocks
    return N_CTR + n // 64 + 1 + (heap_blocks(n) * HEAP_BLK if blocks else 0)
