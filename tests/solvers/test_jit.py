"""The numba helpers every kernel shares (dvf.jit)."""

import numpy as np
from numba import njit

from dvf.jit import prefetch


@njit
def _sum_with_prefetch(a, cols):
    s = 0.0
    for k in range(cols.shape[0]):
        if k + 4 < cols.shape[0]:
            prefetch(a, 1, cols[k + 4])
        s += a[1, cols[k]]
    return s


def test_prefetch_is_a_hint_in_the_compiled_code_and_changes_no_result():
    a = np.random.default_rng(0).random((3, 10_000))
    cols = np.random.default_rng(1).integers(0, 10_000, 500)
    assert _sum_with_prefetch(a, cols) == sum(a[1, c] for c in cols)  # the same order
    ir = _sum_with_prefetch.inspect_llvm(_sum_with_prefetch.signatures[0])
    assert "call void @llvm.prefetch" in ir
