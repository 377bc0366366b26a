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
    """Run the exact solver directly (arrays, not datasets)."""
    from dvf.solvers import event

    sc = dvf.as_scene(scene)
    if v0 is None:
        v0 = sc.initial_velocities(members)
    return sc, event.solve(sc, v0, **kw)
