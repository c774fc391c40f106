"""`hybridpos machine`: the reference machine's structural modes across the Y travel, as a table and a figure.

Drives locked, linearised MuJoCo model (sim_node.modal): the first x, y and z modes at the TCP for Y positions
across the travel. This is where a fixed estimator model goes wrong off the bridge centre.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hybridpos.config import DEFAULT_CONFIG, load_config


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("machine", help="structural modes of the reference machine across Y (table + figure)",
                       description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="machine configuration YAML")
    p.add_argument("--figure", type=Path, default=Path("reports") / "machine" / "modes_across_y.png",
                   help="PNG to write (default: reports/machine/modes_across_y.png)")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim_node.modal import modes

    config = load_config(args.config)
    low, high = config.travel.y_m
    ys = np.linspace(low, high, 21)
    rows = [modes(config.plant, config.timing.physics_period_s, float(y)) for y in ys]
    first = {axis: np.array([m.first(axis) for m in rows]) for axis in "xyz"}
    print("   y (m)      Q    first x mode (Hz)   first z mode (Hz)   first y mode (Hz)")
    for y, m, fx, fz, fy in zip(ys, rows, first["x"], first["z"], first["y"]):
        print(f"{y:8.2f}  {m.q:5.3f}  {fx:18.2f}  {fz:18.2f}  {fy:18.2f}")
    centre = first["x"][len(ys) // 2]
    at_08 = np.interp(0.8, ys, first["x"])
    print(f"coupled x mode: {centre:.2f} Hz at the centre, {at_08:.2f} Hz at y = 0.8 m "
          f"({100 * (at_08 / centre - 1):+.1f} %)")
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=120)
    for axis, style in (("x", "-"), ("z", "--")):  # the y mode (guides only) does not move with y
        ax.plot(ys, first[axis], style, label=f"first {axis} mode at the TCP (coupled bridge mode)")
    for y in (-0.8, 0.0, 0.8):
        ax.axvline(y, color="0.8", lw=0.8, zorder=0)
    ax.set_xlabel("Y slide position y (m)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title("Reference gantry: bridge modes across the Y travel (drives locked)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    args.figure.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.figure)
    print(f"figure: {args.figure}")
    return 0
