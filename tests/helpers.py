import dvf


def channel(layers, profile, *, width=0.01, density=1.0, pressure=1.0, mu_d=0.3, mu_s=0.5,
            gravity=9.81, t_end=10.0, run=None, **extra):
    """A scene mapping: a vertical channel between rough plates, unless ``extra`` says otherwise."""
    scene = {"layers": layers, "width": width, "density": density, "pressure": pressure,
             "mu_d": mu_d, "mu_s": mu_s, "gravity": gravity, "profile": profile,
             "run": run if run is not None else {"t_end": t_end, "samples": 11}}
    scene.update(extra)
    return scene


def values(v):
    return {"kind": "values", "values": [float(x) for x in v]}




def solve(scene, v0=None, members=1, **kw):
    """Run the exact solver directly (arrays, not datasets), its event log kept unless
    ``events=False``."""
    from dvf.solvers import event

    sc = dvf.as_scene(scene)
    if v0 is None:
        v0 = sc.initial_velocities(members)
    return sc, event.solve(sc, v0, **{"events": True, **kw})


#: CF findings of the IOOS compliance checker that dvf keeps on purpose: none. A dataset
#: with any other finding (error, warning or the checker's own exception) fails.
CF_KEPT = ()


def cf_problems(path):
    """Every finding of ``compliance-checker --test=cf:1.10`` on ``path`` (errors and
    warnings of every priority, and checks that raised), as lines."""
    from compliance_checker.runner import CheckSuite

    cs = CheckSuite()
    cs.load_all_available_checkers()
    ds = cs.load_dataset(str(path))
    try:
        results, errors = cs.run_all(ds, ["cf:1.10"], skip_checks=[])["cf:1.10"]
    finally:
        ds.close()
    out = [f"the checker failed in {name}: {err[0]}" for name, err in errors.items()]
    for r in cs.build_structure("cf:1.10", results, str(path))["all_priorities"]:
        failed = r.value[0] < r.value[1] if isinstance(r.value, tuple) else not r.value
        if failed:
            out += [f"[priority {r.weight}] {r.name}: {m}" for m in r.msgs]
    return [line for line in out if not any(k in line for k in CF_KEPT)]


def assert_cf(path):
    problems = cf_problems(path)
    assert not problems, f"{path} is not CF-1.10 compliant:\n" + "\n".join(problems)
