"""`dvf bench event`: the figures it prints come from real runs (nothing is timed here)."""

import numpy as np
import pytest
from click.testing import CliRunner

from dvf import Scene
from dvf.bench import event as bench
from dvf.cli import main


def test_the_latency_chase_is_one_cycle_through_every_entry():
    nxt = bench.random_cycle(1000, seed=3)
    seen = np.zeros(1000, bool)
    j = 0
    for _ in range(1000):
        assert not seen[j]
        seen[j] = True
        j = nxt[j]
    assert j == 0 and seen.all()
    assert np.isfinite(bench.load_latency(1 << 16, steps=10_000))


def test_scaling_runs_every_size_and_counts_every_merge():
    lines = []
    out = bench.scaling_benchmark(sizes=(1000, 10_000, 100_000), repeat=1, echo=lines.append)
    assert [n for n, _ in out["rows"]] == [1000, 10_000, 100_000]
    # a white channel between rough plates only merges: N - 1 events a member
    assert " 999000 " in lines[2] and " 999900 " in lines[3] and " 999990 " in lines[4]
    assert np.isfinite(out["exponent"]) and "N^" in lines[-1]


def test_the_scaling_flag_stops_at_max_layers():
    res = CliRunner().invoke(main, ["bench", "event", "--scaling", "--max-layers", "1000",
                                    "--repeat", "1"])
    assert res.exit_code == 0, res.output
    rows = [line for line in res.output.splitlines() if line.strip().startswith("1000 ")]
    assert len(rows) == 1 and "10000 " not in res.output


@pytest.mark.parametrize("layered", [False, True])
def test_a_large_run_allocates_its_state_and_no_more(layered):
    """Peak memory of a block-queue run (2^17 layers): the solver state, within 1 byte a
    layer for the outputs and small buffers, plus mu_d P (N + 1 floats) where mu_d is
    not the same at every interface. A uniform capacity is passed as one value, and the
    cross-section shares are computed per plug, not kept (the build before held 24 bytes
    a layer more: mu_d P, mu_s P and the shares)."""
    import tracemalloc

    from dvf.solvers import event

    n = 1 << 17
    scene = bench.white_channel(n)
    if layered:
        mu_d = np.full(n + 1, 0.3)
        mu_d[n // 2] = 0.25  # still merge-only: every mu_d P within the weakest mu_s P
        scene = Scene.from_dict(dict(scene.source, mu_d=mu_d.tolist()))
        assert not event.can_split(scene)
    v0 = scene.initial_velocities(1)
    event.solve(scene, v0, velocity=False, events=False)  # compiled outside the trace
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        event.solve(scene, v0, velocity=False, events=False)
        peak = (tracemalloc.get_traced_memory()[1] - base) / n
    finally:
        tracemalloc.stop()
    state = event.state_bytes_per_layer(n)
    # 68 in F and I, 20 for the queue's blocks, 1/8 for the plug bitmap, 5.7 for the
    # 1414 blocks the queue keeps whatever N (its 705 buckets' own and as many spare)
    assert state < 95
    extra = 8 if layered else 0
    assert state + extra <= peak <= state + extra + 1, (peak, state)
