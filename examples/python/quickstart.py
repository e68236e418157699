#!/usr/bin/env python3
"""shoal from Python in a page: run the paper's scenario, read its claims and columns, and
plot Fig. 5 (the containment error of each follower) with matplotlib if it is installed.

    python3 examples/python/quickstart.py                 # the paper, 550 s
    python3 examples/python/quickstart.py --horizon 60 --out fig5.png

Needs the shoal package (pip install ./crates/shoal-py); matplotlib for the figure.
"""

import argparse
import sys

import shoal


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=None, help="simulated seconds (the paper's 550)")
    ap.add_argument("--out", default="fig5_containment_error.png", help="the figure's file")
    args = ap.parse_args()

    scenario = shoal.paper()
    print(scenario)
    run = shoal.run(scenario, horizon=args.horizon, progress=True)

    judged = [c for c in run.claims if c["status"] != "info"]
    for c in judged:
        print(f"{c['status']:>4}  {c['quantity']}: {c['measured']} (expected {c['expected']})")
    passed = sum(c["status"] == "pass" for c in judged)
    print(f"{passed} of {len(judged)} claims pass")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure (pip install matplotlib)")
        return 0
    fig, ax = plt.subplots(figsize=(7, 4))
    for name in scenario.followers:
        ax.semilogy(run.time, run[f"{name}.ec_norm"], label=name, linewidth=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("‖E_c‖ (m)")
    ax.set_title("Fig. 5: containment error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
