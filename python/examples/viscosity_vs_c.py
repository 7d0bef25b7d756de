"""Viscosity ratio of a random monolayer snapshot against area fraction, in simple shear.

For each area fraction c a random configuration of N spheres is made in the shear flow's
reproducing (Lees–Edwards) cell and solved once with the fast solver and lubrication; the
particle stress gives the monolayer's viscosity η = Σ:E/(2E:E), plotted as the ratio to its
dilute value (10/3)μac (1 at c → 0). Several seeds per c give an error bar. A snapshot is not a
steady-state average (for that, run a scene's [run] with monolayer_sd.Simulation).

    python python/examples/viscosity_vs_c.py [--n 200] [--seeds 3] [--out out/viscosity_vs_c.png]
"""
import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import monolayer_sd as m  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="spheres per snapshot")
    ap.add_argument("--seeds", type=int, default=3, help="snapshots per area fraction")
    ap.add_argument("--fractions", type=str, default="0.05,0.1,0.2,0.3,0.4,0.5,0.6")
    ap.add_argument("--out", default="out/viscosity_vs_c.png", help="the PNG (its directory is made)")
    args = ap.parse_args()

    shear = m.Flow.four_roll(0.0, 1.0)  # u = (y, 0)
    hydro = m.Hydrodynamics(level="FTS", lubrication=True, method="fast", tolerance=1e-4)
    fractions = [float(c) for c in args.fractions.split(",")]
    means, errors = [], []
    for c in fractions:
        ratios = []
        for seed in range(args.seeds):
            s = m.Suspension.random(args.n, c, flow=shear, seed=seed)
            r = m.solve(s, hydrodynamics=hydro)
            ratios.append(r.response["viscosity_ratio"])
        ratios = np.array(ratios)
        means.append(ratios.mean())
        errors.append(ratios.std(ddof=1) / np.sqrt(len(ratios)) if len(ratios) > 1 else 0.0)
        print(f"c = {c:.2f}: viscosity ratio {means[-1]:.4f} ± {errors[-1]:.4f} ({args.seeds} snapshots, N = {args.n})")

    fig, ax = plt.subplots(figsize=(5, 3.6))
    ax.errorbar(fractions, means, yerr=errors, marker="o", capsize=3)
    ax.axhline(1.0, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("area fraction c")
    ax.set_ylabel(r"$\eta / (\frac{10}{3}\mu a c)$")
    ax.set_title(f"snapshots in shear, N = {args.n}, FTS + lubrication", fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
