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
stack of the onset rule), ``HID`` / ``HPREV`` / ``HPOS`` (event queue: next
and previous entry in a bucket, the bucket of an interface or -1), ``JOINS``
(interfaces joined at the current event time).

``ctr`` (int64, ``C_*``): counters, flags and the resume point of a batch,
then from ``C_PLUGMAP`` a bitmap of the plugs: bit ``a % 64`` of word
``C_PLUGMAP + a // 64`` is set where a cluster of two layers or more starts at
layer ``a`` (so a record visits the plugs, not every cluster).
That is 6*8 + 8*4 = 80 bytes per layer, and 1/8 for the bitmap.
"""


F_V, F_A, F_T0, F_M, F_HKEY, F_TSPLIT = 0, 1, 2, 3, 4, 5
N_F = 6
I_CEND, I_CSTART, I_S, I_STACK, I_HID, I_HPOS, I_JOINS, I_HPREV = 0, 1, 2, 3, 4, 5, 6, 7
N_I = 8

(C_CLUSTERS, C_PLUGS, C_AMBIG, C_EVENTS, C_STUCK_A, C_STUCK_B, C_LOGN, C_STATUS, C_KOUT,
 C_DIAGN, C_HSIZE, C_ROW, C_PHASE, C_RESULT, C_BUDGET, C_LAST) = range(16)
C_BUCKET = 16  # 65 bucket heads of the radix heap follow
C_MASK = C_BUCKET + 65  # bit b set: bucket b of the radix heap is not empty
C_REC = C_BUCKET + 66  # events of the member when its last output was recorded
C_PLUGMAP = C_BUCKET + 67  # the plug bitmap follows, ``N // 64 + 1`` words
N_CTR = C_PLUGMAP  # counters before the bitmap


def ctr_size(n):
    """Length of ``ctr`` for ``n`` layers (counters and the plug bitmap)."""
    return N_CTR + n // 64 + 1
