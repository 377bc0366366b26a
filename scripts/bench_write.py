"""How fast, and how small, dvf's netCDF writes are with each filter netCDF4 ships here.

    python scripts/bench_write.py [--layers N] [--samples K] [--repeat R]

Runs one exact white-noise channel (default 10^6 layers, velocities at 32 log-spaced
times: 256 MB of raw arrays, the case of a large ``dvf run``) and writes its dataset
with each filter in turn, in one run, side by side: zlib at levels 1 and 4 (dvf's
default before this measurement: level 4 with HDF5's shuffle), and blosc's lz4, lz4hc,
zlib and zstd codecs (with byte shuffle) where netCDF4 has blosc. For each: the best
write time of ``--repeat``, the raw bytes over it (MB/s), the file's size against
zlib 4's, and the time to read every variable back. A filter that fails on this
data (blosc refuses buffers it cannot compress, here a "NetCDF: HDF error") says so.
``--profile random_walk`` writes a flow that stays rough (far less compressible).
"""

import argparse
import os
import tempfile
import time

import netCDF4
import numpy as np

import dvf
from dvf import store

FILTERS = {
    "zlib 4 (before)": dict(zlib=True, complevel=4),
    "zlib 1": dict(zlib=True, complevel=1),
    "blosc lz4 5": dict(compression="blosc_lz4", complevel=5, blosc_shuffle=1),
    "blosc lz4hc 5": dict(compression="blosc_lz4hc", complevel=5, blosc_shuffle=1),
    "blosc zlib 4": dict(compression="blosc_zlib", complevel=4, blosc_shuffle=1),
    "blosc zstd 1": dict(compression="blosc_zstd", complevel=1, blosc_shuffle=1),
    "blosc zstd 3": dict(compression="blosc_zstd", complevel=3, blosc_shuffle=1),
}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--layers", type=int, default=1_000_000)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--profile", default="white", choices=["white", "random_walk"])
    args = ap.parse_args()
    ds = dvf.simulate({"layers": args.layers, "width": 1e-3, "density": 1500.0,
                       "pressure": 100.0, "mu_d": 0.3, "mu_s": 0.5,
                       "profile": {"kind": args.profile, "mean": 5.0, "seed": 1},
                       "run": {"t_end": 100.0, "samples": args.samples, "spacing": "log"}},
                      events=False)
    raw = sum(v.nbytes for v in ds.variables.values())
    have_blosc = bool(getattr(netCDF4, "__has_blosc_support__", False))
    print(f"{args.layers} layers x {args.samples} times: {raw / 1e6:.0f} MB of raw arrays; "
          f"netCDF4 {netCDF4.__version__}, HDF5 {netCDF4.__hdf5libversion__}, blosc "
          f"{'yes' if have_blosc else 'no'}")
    print(f"{'filter':18s} {'write (s)':>9s} {'MB/s':>7s} {'size (MB)':>9s} "
          f"{'size / zlib 4':>13s} {'read (s)':>8s}")
    sizes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, filt in FILTERS.items():
            if "compression" in filt and not have_blosc:
                continue
            path = os.path.join(tmp, "out.nc")
            best = np.inf
            try:
                for _ in range(args.repeat):
                    t0 = time.perf_counter()
                    store.write_netcdf(ds, path, compression=filt)
                    best = min(best, time.perf_counter() - t0)
            except (RuntimeError, ValueError) as err:  # a filter that cannot write this data
                print(f"{name:18s} fails: {str(err).splitlines()[-1][:80]}")
                continue
            size = os.path.getsize(path)
            sizes[name] = size
            t0 = time.perf_counter()
            import xarray as xr

            with xr.open_dataset(path) as back:
                back.load()
            read = time.perf_counter() - t0
            ref = sizes.get("zlib 4 (before)", size)
            print(f"{name:18s} {best:9.2f} {raw / best / 1e6:7.0f} {size / 1e6:9.1f} "
                  f"{size / ref:13.2f} {read:8.2f}")


if __name__ == "__main__":
    main()
