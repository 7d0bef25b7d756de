#!/usr/bin/env python3
"""Figures and tables of the pilot studies in docs/rheology.md (needs matplotlib, numpy).

    python3 docs/studies/analyse_pilots.py RUNS_DIR     # RUNS_DIR holds transient/, crystal/, size/

Reads each sweep directory's manifest.json and the points' summary.json / timeseries.csv
(written by `monolayer-sd sweep` and `monolayer-sd run`), writes docs/img/pilot_*.png and prints
the tables quoted in docs/rheology.md. The exponential fit of the seed-mean start-up curve is
the same model and method as rheology::fit_transient (least squares, linear in η∞ and η0 − η∞
at fixed α, golden-section search on ln α in [ln 1e-3, ln 1e3]).
"""
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
IMG = os.path.join(HERE, "..", "img")


def points(sweep):
    m = json.load(open(os.path.join(sweep, "manifest.json")))
    for p in m["points"]:
        d = os.path.join(sweep, "points", p["name"])
        s = os.path.join(d, "summary.json")
        if not os.path.exists(s):
            continue
        params = p["params"]
        if isinstance(params, list):
            params = {k: v for k, v in params}
        rows = list(csv.DictReader(open(os.path.join(d, "timeseries.csv"))))
        ts = {k: np.array([float(r[k]) if r[k] not in ("", "NaN") else np.nan for r in rows]) for k in rows[0]}
        yield p["name"], params, json.load(open(s)), ts


def fit_transient(strain, eta):
    def solve(alpha):
        e = np.exp(-alpha * strain)
        a = np.array([[len(e), e.sum()], [e.sum(), (e * e).sum()]])
        b = np.array([eta.sum(), (e * eta).sum()])
        c0, c1 = np.linalg.solve(a, b)
        return ((eta - c0 - c1 * e) ** 2).sum(), c0, c1

    lo, hi = math.log(1e-3), math.log(1e3)
    g = 0.5 * (math.sqrt(5) - 1)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = solve(math.exp(x1))[0], solve(math.exp(x2))[0]
    for _ in range(200):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = solve(math.exp(x1))[0]
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = solve(math.exp(x2))[0]
        if hi - lo < 1e-10:
            break
    alpha = math.exp(0.5 * (lo + hi))
    r, c0, c1 = solve(alpha)
    if not 1.01e-3 < alpha < 0.99e3:  # on the search bounds: not determined (summary.json: null)
        return float("nan"), float("nan"), float("nan"), math.sqrt(r / len(eta))
    return alpha, c0, c0 + c1, math.sqrt(r / len(eta))


def beta(lam):
    return round((1 - lam) / 2, 4)


def transient(sweep):
    by_beta = {}
    for name, p, s, ts in points(sweep):
        b = beta(p["flow.four_roll.lambda"])
        by_beta.setdefault(b, []).append((p["particles.random.seed"], s, ts))
    print("## transient: β (λ) | α per seed | mean ± se | seed-mean fit α | η0 | η∞ | rms | window mean η per seed | wall s per seed")
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    ab = []
    for b in sorted(by_beta):
        runs = by_beta[b]
        al = [r[1]["transient_fit"]["alpha"] if r[1].get("transient_fit") else float("nan") for r in runs]
        fin = [a for a in al if math.isfinite(a)]
        n = min(len(r[2]["strain"]) for r in runs)
        st = runs[0][2]["strain"][:n]
        eta = np.mean([r[2]["viscosity_ratio"][:n] for r in runs], axis=0)
        a, ei, e0, rms = fit_transient(st, eta)
        wall = sum(r[1]["wall_seconds"] for r in runs)
        m = np.mean(fin) if fin else float("nan")
        se = np.std(fin, ddof=1) / math.sqrt(len(fin)) if len(fin) > 1 else float("nan")
        lam = 1 - 2 * b
        win = ", ".join(f"{r[1]['terminal']['viscosity_ratio']['mean']:.2f}" for r in runs)
        walls = ", ".join(f"{r[1]['wall_seconds']:.0f}" for r in runs)
        f = lambda x, d=2: "—" if not math.isfinite(x) else f"{x:.{d}f}"  # noqa: E731
        print(
            f"| {b} ({lam:g}) | {', '.join(f(x) for x in al)} | {f(m)} ± {f(se)} | {f(a)} | {f(e0, 3)} | {f(ei, 3)} | "
            f"{rms:.3f} | {win} | {walls} |"
        )
        ab.append((b, a, m, se))
        (l,) = ax[0].plot(st, eta, lw=1.2, label=f"β = {b}")
        if math.isfinite(a):
            ax[0].plot(st, ei + (e0 - ei) * np.exp(-a * st), "--", color=l.get_color(), lw=0.9)
    ax[0].set_xlabel("strain")
    ax[0].set_ylabel("η/η_dil (mean over seeds)")
    ax[0].set_title("start-up viscosity, rough δ = 0.01, c = 0.4, N = 50 (dashed: fit)")
    ax[0].legend(fontsize=8)
    ab = np.array(ab)
    ax[1].errorbar(ab[:, 0], ab[:, 2], yerr=np.nan_to_num(ab[:, 3]), fmt="o", label="mean of per-run fits ± se")
    ax[1].plot(ab[:, 0], ab[:, 1], "s", mfc="none", label="fit of the seed-mean curve")
    ax[1].set_xlabel("β = (1 − λ)/2")
    ax[1].set_ylabel("α (per unit strain)")
    ax[1].set_title("transient rate α against β")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(IMG, "pilot_transient_alpha.png"), dpi=110)


def shell_contrast(point_dir):
    """Angular contrast of g(r, θ) in the second-neighbour shell r ∈ [3.5, 4.1] a: max over θ of
    the shell mean / its mean over θ (≈ 1 plus noise for an isotropic liquid; large when the
    second neighbours sit at preferred angles, as in a crystal or a layered, string phase)."""
    rows = list(csv.DictReader(open(os.path.join(point_dir, "pair_distribution.csv"))))
    by = {}
    for r in rows:
        if 3.5 <= float(r["r_over_a"]) <= 4.1:
            by.setdefault(float(r["theta_deg"]), []).append(float(r["g"]))
    m = np.array([np.mean(v) for v in by.values()])
    return m.max() / m.mean()


def g_panels(sweep, tag, c, names_betas):
    """g(r, θ) of the points `names_betas` [(name, β)] at area fraction c, side by side (polar)."""
    fig, ax = plt.subplots(1, len(names_betas), figsize=(4.2 * len(names_betas), 4.2), subplot_kw={"projection": "polar"})
    for a, (name, b) in zip(np.atleast_1d(ax), names_betas):
        rows = list(csv.DictReader(open(os.path.join(sweep, "points", name, "pair_distribution.csv"))))
        rs = sorted({float(r["r_over_a"]) for r in rows})
        ts = sorted({float(r["theta_deg"]) for r in rows})
        g = np.zeros((len(ts), len(rs)))
        for r in rows:
            g[ts.index(float(r["theta_deg"])), rs.index(float(r["r_over_a"]))] = float(r["g"])
        dr, dt = rs[1] - rs[0], ts[1] - ts[0]
        te = np.radians(np.append(np.array(ts) - dt / 2, ts[-1] + dt / 2))
        re = np.append(np.array(rs) - dr / 2, rs[-1] + dr / 2)
        m = a.pcolormesh(te, re, g.T, vmin=0, vmax=3, cmap="viridis")
        a.set_title(f"β = {b}", fontsize=10)
        a.set_yticklabels([])
    fig.colorbar(m, ax=ax, shrink=0.7, label="g(r, θ)  (r from 2a to 8a; θ from the x axis)")
    fig.suptitle(f"g(r, θ) over each run's window, c = {c}")
    fig.savefig(os.path.join(IMG, f"pilot_g_{tag}_c{c}.png"), dpi=100)


def crystal(sweep, tag, title):
    print(f"## {tag}: N, strain | c | β | ψ6 at start | ψ6 mean over the last 2 strain | max ψ6 | 2nd-shell contrast of g | η/η_dil | contacts/particle | overlaps | steady")
    series, names = {}, {}
    for name, p, s, ts in points(sweep):
        c, b = p["particles.random.area_fraction"], beta(p["flow.four_roll.lambda"])
        t = s["terminal"]
        late = ts["strain"] >= ts["strain"][-1] - 2.0
        psi = ts["psi6"]
        n = s["provenance"]["scene"]["particles"]["random"]["n"]
        cpp = (s.get("contact") or {}).get("contacts_per_particle") or {}
        print(
            f"| {n}, {ts['strain'][-1]:g} | {c} | {b} | {psi[0]:.3f} | {np.nanmean(psi[late]):.3f} | {np.nanmax(psi):.3f} | "
            f"{shell_contrast(os.path.join(sweep, 'points', name)):.2f} | "
            f"{t['viscosity_ratio']['mean']:.2f} ± {t['viscosity_ratio']['standard_error']:.2f} | "
            f"{cpp.get('mean', float('nan')):.2f} | {s['overlaps_resolved']} | {'yes' if s['steady_state']['detected'] else 'no'} |"
        )
        series[(c, b)] = (ts["strain"], psi)
        names[(c, b)] = name
    cs = sorted({k[0] for k in series})
    bs = sorted({k[1] for k in series})
    fig, ax = plt.subplots(1, len(bs), figsize=(4.2 * len(bs), 3.8), sharey=True, squeeze=False)
    for j, b in enumerate(bs):
        for c in cs:
            if (c, b) in series:
                st, psi = series[(c, b)]
                ax[0][j].plot(st, psi, lw=1, label=f"c = {c}")
        ax[0][j].set_title(f"β = {b}")
        ax[0][j].set_xlabel("strain")
        ax[0][j].legend(fontsize=8)
    ax[0][0].set_ylabel("ψ6 = |⟨ψ6⟩| (global)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(os.path.join(IMG, f"pilot_psi6_vs_strain_{tag}.png"), dpi=110)
    for c in cs[-1:] if tag == "crystal" else cs:
        g_panels(sweep, tag, c, [(names[(c, b)], b) for b in bs if (c, b) in names])


def size(sweep):
    print("## size: N, seeds, eta per run, mean ± se, window, overlaps, wall s")
    by = {}
    for name, p, s, ts in points(sweep):
        by.setdefault(p["particles.random.n"], []).append(s)
    xs = []
    for n in sorted(by):
        e = [s["terminal"]["viscosity_ratio"]["mean"] for s in by[n]]
        m = np.mean(e)
        se = np.std(e, ddof=1) / math.sqrt(len(e)) if len(e) > 1 else by[n][0]["terminal"]["viscosity_ratio"]["standard_error"]
        w = by[n][0]["averaged_over_strain"]
        print(f"| {n} | {len(e)} | {', '.join(f'{x:.3f}' for x in e)} | {m:.3f} ± {se:.3f} | {w} | {[s['overlaps_resolved'] for s in by[n]]} | {[round(s['wall_seconds']) for s in by[n]]} |")
        xs.append((n, m, se))
    xs = np.array(xs)
    fig, ax = plt.subplots(figsize=(5, 3.8))
    ax.errorbar(xs[:, 0], xs[:, 1], yerr=xs[:, 2], fmt="o-")
    ax.set_xscale("log")
    ax.set_xlabel("N (spheres)")
    ax.set_ylabel("η/η_dil")
    ax.set_title("simple shear, c = 0.4, asperities δ = 0.0034")
    fig.tight_layout()
    fig.savefig(os.path.join(IMG, "pilot_viscosity_vs_n.png"), dpi=110)


if __name__ == "__main__":
    runs = sys.argv[1] if len(sys.argv) > 1 else "/work/runs"
    jobs = [
        ("transient", transient),
        ("crystal", lambda d: crystal(d, "crystal", "global bond order ψ6 over strain: 50 spheres, asperities δ = 0.0034 a")),
        ("crystal_long", lambda d: crystal(d, "crystal_long", "global bond order ψ6 over strain: 100 spheres, asperities δ = 0.0034 a")),
        ("size", size),
    ]
    for study, f in jobs:
        d = os.path.join(runs, study)
        if os.path.exists(os.path.join(d, "manifest.json")):
            f(d)
