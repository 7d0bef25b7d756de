#!/usr/bin/env python3
"""Same physics and speed against error of the time-stepping schemes (docs/performance.md
"Whole runs"). Reads the sweeps of docs/scheme_check/*.toml run into DIR/MODEL_VARIANT
(`monolayer-sd sweep docs/scheme_check/MODEL_VARIANT.toml --out DIR/MODEL_VARIANT`), prints, per
model and variant, the seed means of eta/eta_dil, N1, N2 and the contact share of eta with their
standard errors across seeds (each run averaged over its own MSER-5 window to its end, the
summary's), the difference of each variant from dp54 in combined standard errors, the
evaluations per strain, hydrodynamic solves per evaluation and CPU seconds per sphere-strain; with --plot PNG, the statistics against the cost.

    python3 docs/scheme_check/compare.py DIR [--plot docs/img/scheme_speed_error.png]
"""
import glob
import json
import math
import os
import sys

MODELS = [
    ("asperity", "asperities δ = 0.0034, ff = 2e-4, c = 0.45, λ = 0.1"),
    ("hardshear", "hard contact δ = 0.01, c = 0.4, simple shear"),
    ("hard", "hard contact δ = 0.01, c = 0.55, λ = 0.8"),
    ("smooth", "smooth, c = 0.3, λ = 0.4"),
]
VARIANTS = [
    ("dp54", "dp54, tolerance 1e-4"),
    ("euler", "euler, max_displacement 0.01, max_step 0.025"),
    ("half", "euler, max_displacement 0.005, max_step 0.0125"),
    ("q95", "euler, 0.95 quantile of the moves 0.01, max_step 0.025"),
    ("q95half", "euler, 0.95 quantile of the moves 0.005, max_step 0.0125"),
    ("midpoint", "midpoint, max_displacement 0.01, max_step 0.025"),
]
STATS = [("eta", "η/η_dil"), ("N1", "N1"), ("N2", "N2"), ("share", "contact share of η")]


def run_values(path):
    s = json.load(open(path))
    t = s["terminal"]
    eta = t["viscosity_ratio"]["mean"]
    c = s.get("contact")
    share = c["viscosity_ratio"]["mean"] / eta if c and c.get("viscosity_ratio") else None
    n = s.get("particles") or s["provenance"]["scene"]["particles"]["random"]["n"]
    strain = s["final_strain"] - s["provenance"].get("from_strain", 0.0)
    cpu = s["provenance"]["cpu_seconds"] / (n * strain)
    return {
        "eta": eta,
        "N1": t["N1"]["mean"],
        "N2": t["N2"]["mean"],
        "share": share,
        "cpu": cpu,
        "evals": s["evaluations"] / s["final_strain"],
        "solves": s["solves"] / max(s["evaluations"], 1) if "solves" in s else float("nan"),
        "start": s["averaged_over_strain"][0],
    }


def se_n(stat):
    return stat[2]


def seed_mean(values):
    v = [x for x in values if x is not None]
    if not v:
        return None
    m = sum(v) / len(v)
    se = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1) / len(v)) if len(v) > 1 else float("nan")
    return m, se, len(v)


def main():
    root = sys.argv[1]
    plot = sys.argv[sys.argv.index("--plot") + 1] if "--plot" in sys.argv else None
    table = {}
    for model, mlabel in MODELS:
        if not glob.glob(os.path.join(root, f"{model}_*", "points", "*", "summary.json")):
            print(f"\n### {mlabel}: not run")
            continue
        print(f"\n### {mlabel}\n")
        print("| variant | seeds | window start | evaluations / strain | solves / evaluation | CPU s per sphere-strain | " + " | ".join(l for _, l in STATS) + " |")
        print("|---" * (6 + len(STATS)) + "|")
        for var, vlabel in VARIANTS:
            runs = [run_values(p) for p in sorted(glob.glob(os.path.join(root, f"{model}_{var}", "points", "*", "summary.json")))]
            if not runs:
                continue
            row = {k: seed_mean([r[k] for r in runs]) for k, _ in STATS}
            row["cpu"] = seed_mean([r["cpu"] for r in runs])
            row["runs"] = runs
            table[(model, var)] = row
            starts = ", ".join(f"{r['start']:g}" for r in runs)
            ev = f"{min(r['evals'] for r in runs):.0f}–{max(r['evals'] for r in runs):.0f}"
            sv = f"{min(r['solves'] for r in runs):.2f}–{max(r['solves'] for r in runs):.2f}"
            cells = []
            for k, _ in STATS:
                if row[k] is None:
                    cells.append("—")
                else:
                    m, se, _ = row[k]
                    cells.append(f"{m:.3f} ± {se:.3f}")
            print(f"| `{vlabel}` | {len(runs)} | {starts} | {ev} | {sv} | {row['cpu'][0]:.4f} | " + " | ".join(cells) + " |")
        ref = table.get((model, "dp54"))
        for var, vlabel in VARIANTS[1:]:
            row = table.get((model, var))
            if not (ref and row):
                continue
            diffs = []
            for k, l in STATS:
                if row[k] is None or ref[k] is None:
                    continue
                d = (row[k][0] - ref[k][0]) / math.hypot(row[k][1], ref[k][1])
                diffs.append(f"{l} {d:+.2f}")
            print(f"\n{vlabel} − dp54, in combined standard errors: " + ", ".join(diffs))
    # the combined table of docs/performance.md "Whole runs"
    print("\n| model | scheme | seeds | evaluations / strain | solves / evaluation | CPU s per sphere-strain | "
          + " | ".join(l for _, l in STATS) + " | − dp54 in combined s.e. (" + ", ".join(l for _, l in STATS) + ") |")
    print("|---" * (7 + len(STATS)) + "|")
    short = {"asperity": "asperities", "hardshear": "hard, c = 0.4, shear", "hard": "hard, c = 0.55, λ = 0.8",
             "smooth": "smooth, c = 0.3, λ = 0.4"}
    for model, _ in MODELS:
        ref = table.get((model, "dp54"))
        for var, _ in VARIANTS:
            row = table.get((model, var))
            if not row:
                continue
            runs = row["runs"]
            cells = ["—" if row[k] is None else f"{row[k][0]:.3f} ± {row[k][1]:.3f}" for k, _ in STATS]
            diffs = "—"
            if ref and var != "dp54":
                diffs = ", ".join(f"{(row[k][0] - ref[k][0]) / math.hypot(row[k][1], ref[k][1]):+.1f}"
                                  for k, _ in STATS if row[k] is not None and ref[k] is not None)
            solves = sum(r["solves"] for r in runs) / len(runs)
            solves = "—" if math.isnan(solves) else f"{solves:.2f}"
            print(f"| {short.get(model, model)} | `{var}` | {len(runs)} | {sum(r['evals'] for r in runs) / len(runs):.0f} | "
                  f"{solves} | {row['cpu'][0]:.4f} | " + " | ".join(cells) + f" | {diffs} |")
    if plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from matplotlib.ticker import LogLocator, NullFormatter

        fig, axes = plt.subplots(2, 2, figsize=(11, 8))
        axes = axes.ravel()
        markers = {"dp54": "o", "euler": "s", "half": "^", "q95": "D", "q95half": "v", "midpoint": "P"}
        colours = {"asperity": "tab:blue", "hardshear": "tab:orange", "hard": "tab:red", "smooth": "tab:green"}
        offsets = {v: 1.0 + 0.04 * (i - 3) for i, (v, _) in enumerate(VARIANTS)}
        for ax, (k, l) in zip(axes, STATS):
            for (model, var), row in table.items():
                ref = table.get((model, "dp54"))
                if row[k] is None or not ref or ref[k] is None:
                    continue
                m, se, _ = row[k]
                r = ref[k][0]
                # the difference from dp54's seed mean, ± the combined standard error (dp54: its own)
                err = se if var == "dp54" else math.hypot(se, ref[k][1])
                scale = abs(r) if k == "eta" else 1.0
                ax.errorbar(row["cpu"][0] * offsets[var], (m - r) / scale, yerr=err / scale, marker=markers[var],
                            color=colours[model], capsize=3, ls="none")
            ax.axhline(0.0, color="0.5", lw=0.8)
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(LogLocator(base=10))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlim(1e-3, 1e0)
            ax.set_xlabel("CPU s per sphere and unit strain (one thread)")
            unit = {"eta": "(η − η_dp54)/η_dp54", "N1": "N1 − N1_dp54  [μ a γ̇ c]", "N2": "N2 − N2_dp54  [μ a γ̇ c]",
                    "share": "contact share − dp54's"}[k]
            ax.set_ylabel(f"{unit}  (± combined s.e.)")
            ax.grid(alpha=0.3)
        from matplotlib.lines import Line2D

        mlabels = dict(MODELS)
        axes[0].legend(handles=[Line2D([], [], color=colours[m], marker="o", ls="none", label=mlabels[m])
                                for m, _ in MODELS if any(k[0] == m for k in table)],
                       fontsize=7, title="model (N = 100)", title_fontsize=7)
        axes[1].legend(handles=[Line2D([], [], color="k", marker=markers[v], ls="none", label=l)
                                for v, l in VARIANTS if any(k[1] == v for k in table)],
                       fontsize=7, title="scheme (seed mean ± s.e.)", title_fontsize=7)
        fig.suptitle("Time stepping: steady statistics, as the difference from dp54 (seed means), against cost; N = 100, strain 10\n"
                     "(dp54 = error-controlled with events; euler = constrained, step by the largest move; "
                     "half = euler at half its step;\nq95 = euler, step by the 0.95 quantile of the moves; q95half = q95 at half its step; midpoint = constrained, second order)")
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        print(f"\nwrote {plot}")


if __name__ == "__main__":
    main()
