# %% [markdown]
# # From a scene to a fitted exponent
#
# A notebook as a percent-script: open it in Jupyter (with jupytext), VS Code or
# Spyder, which run it cell by cell, or run it whole with `python docs/tutorial.py`
# (it works in a scratch folder and prints what it finds; the tests run it so).
# It goes from one scene to the growth exponent of extremal plugs on white noise,
# with its interval and the prediction beside it ([model.md](model.md), E9).

# %%
import os
import tempfile

import matplotlib

matplotlib.use("Agg")  # figures to files; in a notebook, drop this line
import matplotlib.pyplot as plt  # noqa: E402

import dvf  # noqa: E402

folder = tempfile.mkdtemp(prefix="dvf-tutorial-")
os.chdir(folder)

# %% [markdown]
# ## One scene
#
# A channel of 2000 layers between rough plates, a white-noise initial profile.
# `dvf.simulate` runs it with the exact solver and returns an `xarray.Dataset`.

# %%
scene = {
    "layers": 2000, "width": 0.001, "density": 1500.0, "pressure": 100.0,
    "mu_d": 0.3, "mu_s": 0.5,
    "profile": {"kind": "white", "mean": 5.0, "amplitude": 1.0, "seed": 1},
    "run": {"t_end": 100.0, "samples": 41, "spacing": "log", "t_first": 1e-4},
}
ds = dvf.simulate(scene)
print(f"{int(ds.attrs['event_count'])} events; clusters at the end: "
      f"{int(ds.cluster_count[-1])}")

fig, ax = plt.subplots()
ds.extremal_plug_width.plot(ax=ax, xscale="log", yscale="log", marker=".")
ax.set_title("one member: mean extremal plug width")
fig.savefig("one_member.png", dpi=90)

# %% [markdown]
# ## An ensemble over N
#
# A sweep runs members of the same scene at every layer count of a grid, on a dask
# cluster, into one netCDF dataset. Member k of point p always draws the same
# profile, whatever the workers. Here the cluster is threads of this process
# (`dvf.run_sweep(..., workers=2)` starts worker processes instead, which a script
# run as a whole allows only under `if __name__ == "__main__":`).

# %%
sweep = """
[sweep]
name = "tutorial"
members = 16
seed = 1
[base]
layers = 1000
width = 0.001
density = 1500.0
pressure = 100.0
mu_d = 0.3
mu_s = 0.5
[base.profile]
kind = "white"
mean = 5.0
[base.run]
t_end = 100.0
samples = 41
spacing = "log"
t_first = 1e-4
[grid]
layers = [500, 1000, 2000, 4000]
"""
with open("tutorial.toml", "w") as f:
    f.write(sweep)
from dask.distributed import Client  # noqa: E402

with Client(processes=False, n_workers=1, threads_per_worker=2) as client:
    sw, data = dvf.run_sweep("tutorial.toml", "tutorial.nc", client=client, keep_parts=False)
print(data.extremal_plug_width.dims, data.sizes["member"], "members")

# %% [markdown]
# ## The exponent
#
# `dvf.fit_dataset` fits `log w = log a + beta log t` over a window found from the
# data, with a bootstrap interval over members, and sets the prediction of E9
# (`beta = 1/(1+H)`, 2 for white noise) beside it with a verdict.

# %%
fits = dvf.fit_dataset(data)
for n in fits.layers.values:
    row = fits.sel(layers=n)
    print(f"N = {n:5d}: beta = {float(row.beta):.3f} "
          f"[{float(row.beta_ci_low):.3f}, {float(row.beta_ci_high):.3f}], "
          f"predicted {float(row.beta_predicted):g}: {str(row.beta_verdict.values)}")

fig, ax = plt.subplots()
ax.errorbar(fits.layers, fits.beta, yerr=[fits.beta - fits.beta_ci_low,
                                          fits.beta_ci_high - fits.beta], marker="o")
ax.axhline(2.0, color="0.5", lw=3, alpha=0.5, label="E9: 1/(1+H) = 2")
ax.set(xscale="log", xlabel="layers N", ylabel="beta")
ax.legend()
fig.savefig("beta.png", dpi=90)

# %% [markdown]
# The exponent rises toward 2 with N: at these sizes an early crossover bends the
# slopes, which the verdicts say where the prediction falls outside the interval.
# Over four or more layer counts `beta_inf` extrapolates beta(N) = beta_inf + a
# N^-omega to N -> infinity; with 16 members and N up to 4000 its interval is wide:
# `scripts/coarsening_study.py` runs the same at up to 10^6 layers, and `dvf report`
# draws all of this.

# %%
print(f"beta_inf = {float(fits.beta_inf):.3g} [{float(fits.beta_inf_ci_low):.3g}, "
      f"{float(fits.beta_inf_ci_high):.3g}]")
print("files in", folder, ":", sorted(os.listdir(folder)))
