"""The stepping solver's error against the exact solver on random laboratory scenes.

    python scripts/stepping_order.py [--scenes 400] [--seed 30]

Draws scenes as ``tests/solvers/test_stepping_coulomb.py`` does (small channels and
pipes, friction per interface, P 10-300 Pa, g up to 30 m/s^2, plate A rough or
smooth), runs each with the exact event solver and with the stepping solver at dt
= 1e-3 and 1e-4 s, and prints: how many scenes are solved to rounding at both dt
(pure merges and stops), how many have ambiguous onsets (left out: two
continuations are consistent there), and over the rest the ratio E(1e-3) / E(1e-4)
(first order: about 10), the error at 1e-4 over the largest speed, and the
constant C = E / (dt * A), A the scene's acceleration scale. About a minute for
400 scenes. A measurement: whatever the numbers are, they are printed.
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "solvers"))
from test_stepping_coulomb import laboratory_scene, stepping_errors  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=400)
    ap.add_argument("--seed", type=int, default=30)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    exact_both = ambiguous = 0
    ratios, fine_rel, const = [], [], []
    for _ in range(args.scenes):
        scene = laboratory_scene(rng)
        exact, speed, accel, (coarse, fine) = stepping_errors(scene, (1e-3, 1e-4))
        if exact.ambiguous_onsets.sum():
            ambiguous += 1
            continue
        if max(coarse, fine) < 1e-10 * speed:
            exact_both += 1
            continue
        ratios.append(coarse / fine if fine > 0 else np.inf)
        fine_rel.append(fine / speed)
        const.append(max(coarse / (1e-3 * accel), fine / (1e-4 * accel)))
    ratios = np.array(ratios)
    print(f"{args.scenes} scenes (seed {args.seed}): {exact_both} exact to rounding at both "
          f"dt, {ambiguous} with ambiguous onsets, {ratios.size} measured")
    print(f"E(1e-3) / E(1e-4): median {np.median(ratios):.3g}, quartiles "
          f"{np.percentile(ratios, 25):.3g} - {np.percentile(ratios, 75):.3g}, "
          f"min {ratios.min():.3g}")
    print(f"E(1e-4) / largest speed: median {np.median(fine_rel):.2g}, max "
          f"{np.max(fine_rel):.2g}")
    print(f"C = E / (dt A): median {np.median(const):.2g}, max {np.max(const):.2g}")


if __name__ == "__main__":
    main()
