"""Scene derivations and initial profiles."""

import math

import numpy as np
import pytest

import dvf
from dvf import profiles

BASE = {"layers": 6, "width": 0.02, "density": 2.0, "pressure": 3.0, "mu_d": 0.2,
        "mu_s": 0.4, "profile": {"kind": "white"}, "run": {"t_end": 1.0}}


def scene(**kw):
    d = dict(BASE)
    d.update(kw)
    return dvf.Scene.from_dict(d)


def test_derived_arrays_with_tilt():
    sc = scene(tilt=30.0, gravity=10.0)
    m = 2.0 * 0.02
    np.testing.assert_allclose(sc.mass, m)
    np.testing.assert_allclose(sc.body_force, m * 10.0 * math.cos(math.radians(30)), rtol=1e-15)
    expected = 3.0 + np.arange(7) * m * 10.0 * 0.5
    np.testing.assert_allclose(sc.pressure, expected, rtol=1e-14)


def test_interface_density_is_the_mean_of_its_layers_even_near_the_float64_limit():
    """dvf.Scene.interface_density: each inner interface has the mean of its two layers'
    densities, exactly; neighbours of 1e308 and 1.5e308 (their masses still finite) give
    1.25e308, not the infinity that adding them first would."""
    sc = scene(density=[1.0, 3.0, 2.5, 7.0, 1e308, 1.5e308])
    np.testing.assert_array_equal(sc.interface_density,
                                  [1.0, 2.0, 2.75, 4.75, 0.5 * 7.0 + 0.5e308, 1.25e308, 1.5e308])
    assert np.all(np.isfinite(sc.interface_density))


def test_smooth_plates_have_no_friction_and_lists_are_per_interface():
    sc = scene(plate_a="smooth", mu_s=[0.0, 0.5, 0.5, 0.6, 0.5, 0.5, 0.5])
    assert sc.mu_s[0] == 0.0 and sc.mu_d[0] == 0.0
    assert sc.mu_s[3] == 0.6 and sc.mu_d[6] == 0.2


def test_output_times():
    sc = scene(run={"t_end": 2.0, "samples": 5})
    np.testing.assert_allclose(sc.times, [0, 0.5, 1.0, 1.5, 2.0])
    sc = scene(run={"t_end": 10.0, "samples": 3, "spacing": "log", "t_first": 0.1})
    np.testing.assert_allclose(sc.times, [0.1, 1.0, 10.0])
    assert sc.times[-1] == 10.0


def _example(kind, layers):
    """A profile table of ``kind`` from its registry entry alone: required numbers 0.5,
    ``values`` a ramp, switches on (``graded``'s ``random``), a ``seed`` where it has one."""
    spec = profiles.KINDS[kind].keys
    table = {"kind": kind}
    for name, _, default in spec:
        if default is profiles.REQUIRED:
            table[name] = list(np.linspace(1.0, 2.0, layers)) if name == "values" else 0.5
        elif default is False:
            table[name] = True
    if "seed" in {name for name, _, _ in spec}:
        table["seed"] = 5
    return table


@pytest.mark.parametrize("kind", sorted(profiles.KINDS))
def test_every_profile_kind_generates_is_seeded_per_member_and_runs(kind):
    n = 64
    table = _example(kind, n)
    p = profiles.validate(table, n)
    a = profiles.generate(p, n, 0.01, profiles.member_seeds(5, 6))
    assert a.shape == (6, n) and np.all(np.isfinite(a))
    np.testing.assert_array_equal(a, profiles.generate(p, n, 0.01, profiles.member_seeds(5, 6)))
    # member k's profile does not depend on the batch it is generated in
    np.testing.assert_array_equal(profiles.generate(p, n, 0.01, profiles.member_seeds(5, 2, 4)),
                                  a[4:6])
    other = profiles.generate(p, n, 0.01, profiles.member_seeds(6, 6))
    if "seed" in table:  # random: members differ, and another master seed differs
        assert not np.array_equal(a[0], a[1])
        assert not np.array_equal(a, other)
    else:  # deterministic: every member the same, whatever the seed
        np.testing.assert_array_equal(a, np.broadcast_to(a[0], a.shape))
        np.testing.assert_array_equal(a, other)
    ds = dvf.simulate({"layers": n, "width": 0.01, "density": 1.0, "pressure": 1.0,
                       "mu_d": 0.3, "mu_s": 0.5, "profile": table,
                       "run": {"t_end": 0.1, "samples": 3}}, member=2)
    np.testing.assert_array_equal(ds["initial_velocity"].values,
                                  profiles.generate(p, n, 0.01, profiles.member_seeds(5, 1, 2))[0])
    assert np.all(np.isfinite(ds["velocity"].values))


def test_graded_and_parabola_formulas():
    p = profiles.validate({"kind": "graded", "mean": 1.0, "amplitude": 2.0}, 5)
    v = profiles.generate(p, 5, 0.1, profiles.member_seeds(0, 1))[0]
    np.testing.assert_allclose(v, [0.0, 0.5, 1.0, 1.5, 2.0])
    p = profiles.validate({"kind": "parabola", "mean": 3.0, "curvature": 2.0}, 4)
    v = profiles.generate(p, 4, 0.25, profiles.member_seeds(0, 1))[0]
    x = (np.arange(4) + 0.5) * 0.25
    np.testing.assert_allclose(v, 3.0 - 2.0 * (x - 0.5) ** 2)


def test_random_walk_is_centred():
    p = profiles.validate({"kind": "random_walk", "mean": 2.0, "amplitude": 0.5}, 100)
    v = profiles.generate(p, 100, 1.0, profiles.member_seeds(0, 4))
    np.testing.assert_allclose(v.mean(axis=1), 2.0, atol=1e-12)


@pytest.mark.parametrize("hurst", [0.2, 0.5, 0.8])
def test_fbm_increment_variance_scales_with_hurst(hurst):
    """Var(v_{i+s} - v_i) ~ s^(2H): the fitted exponent within 0.05 of 2H (512 members)."""
    n = 512
    p = profiles.validate({"kind": "fbm", "hurst": hurst}, n)
    v = profiles.generate(p, n, 1.0, profiles.member_seeds(1, 512))
    lags = np.array([1, 2, 4, 8, 16, 32])
    var = [np.var(v[:, s:] - v[:, :-s]) for s in lags]
    slope = np.polyfit(np.log(lags), np.log(var), 1)[0]
    assert slope == pytest.approx(2 * hurst, abs=0.05)
    assert var[0] == pytest.approx(1.0, rel=0.05)  # unit-variance increments


def test_smooth_correlation_length():
    """Correlation exp(-dx^2 / (2 l^2)): at dx = l it is exp(-1/2) within 0.05."""
    n, d, ell = 400, 0.01, 0.1
    p = profiles.validate({"kind": "smooth", "correlation": ell}, n)
    v = profiles.generate(p, n, d, profiles.member_seeds(2, 400))
    lag = int(round(ell / d))
    corr = np.mean(v[:, lag:] * v[:, :-lag]) / np.mean(v * v)
    assert corr == pytest.approx(math.exp(-0.5), abs=0.05)
    assert np.mean(v * v) == pytest.approx(1.0, rel=0.1)


@pytest.mark.parametrize("table,key", [
    ({"kind": "white", "hurst": 0.5}, "profile.hurst"),
    ({"kind": "fbm"}, "profile.hurst"),
    ({"kind": "fbm", "hurst": 1.0}, "profile.hurst"),
    ({"kind": "parabola"}, "profile.curvature"),
    ({"kind": "graded", "seed": 3}, "profile.seed"),
    ({"kind": "values", "values": [1.0, 2.0]}, "profile.values"),
    ({"mean": 1.0}, "profile.kind"),
])
def test_profile_validation_names_the_key(table, key):
    with pytest.raises(dvf.InputError) as err:
        profiles.validate(table, 6)
    assert err.value.key == key
