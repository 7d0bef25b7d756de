#!/usr/bin/env python3
"""Transverse self-diffusion of the sheared Brownian monolayer (docs/brownian.md "Rheology
against Pe"). Reads each point's self_diffusion.csv in docs/studies/brownian_shear/data, prints
per Péclet number the seed mean ± standard error of D_yy/(γ̇a²) = slope/2 of msd_y (gradient
direction, relative to the layer's mean, in a² per unit strain) fitted over lags of 1 to 3
strain, and with --plot PNG draws msd_y against the lag for every run.

    python3 docs/studies/brownian_shear/diffusion.py [--plot docs/img/brownian_shear_msd.png]
"""
import csv
import glob
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
FIT = (1.0, 3.0)


def runs():
    out = {}
    for f in sorted(glob.glob(os.path.join(HERE, "data", "points", "*", "self_diffusion.csv"))):
        params = json.load(open(os.path.join(os.path.dirname(f), "params.json")))["params"]
        rows = list(csv.DictReader(open(f)))
        lag = [float(r["lag_strain"]) for r in rows]
        msd_y = [float(r["msd_y"]) for r in rows]
        out.setdefault(params["brownian.peclet"], []).append((lag, msd_y))
    return out


def slope(xs, ys):
    n = len(xs)
    mx, my = sum(xs) / n, sum(ys) / n
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def main():
    data = runs()
    print("| Pe | seeds | D_yy/(γ̇a²), lags 1–3 strain | 1/Pe (D0/γ̇a²) |")
    print("|---|---|---|---|")
    for pe, rs in sorted(data.items()):
        ds = []
        for lag, msd in rs:
            sel = [(x, y) for x, y in zip(lag, msd) if FIT[0] <= x <= FIT[1]]
            ds.append(0.5 * slope([p[0] for p in sel], [p[1] for p in sel]))
        m = sum(ds) / len(ds)
        se = math.sqrt(sum((d - m) ** 2 for d in ds) / (len(ds) * (len(ds) - 1)))
        label = "1e12 (∞)" if pe > 1e6 else f"{pe:g}"
        print(f"| {label} | {len(ds)} | {m:.3f} ± {se:.3f} | {1 / pe:.3g} |")
    if "--plot" in sys.argv:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 4.2))
        colours = ["C0", "C1", "C2", "C3"]
        for (pe, rs), c in zip(sorted(data.items()), colours):
            label = "Pe = ∞ (1e12)" if pe > 1e6 else f"Pe = {pe:g}"
            for k, (lag, msd) in enumerate(rs):
                ax.loglog(lag, msd, color=c, lw=1, label=label if k == 0 else None)
        xs = [0.05, 4.0]
        ax.loglog(xs, [2 * 0.1 * x for x in xs], "k--", lw=0.8, label="2·0.1·γ̇t (diffusive)")
        ax.set_xlabel("lag γ̇τ (strain)")
        ax.set_ylabel("transverse MSD ⟨(Δy − Δȳ)²⟩ N/(N−1) / a²")
        ax.set_title("Sheared Brownian monolayer, c = 0.4, N = 100, hard contact δ = 0.01a", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(sys.argv[sys.argv.index("--plot") + 1], dpi=130)


if __name__ == "__main__":
    main()
