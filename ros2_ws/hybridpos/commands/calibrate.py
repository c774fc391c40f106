"""`hybridpos calibrate`: tune the bridge frequencies so the uncompensated mousehole shows the paper's 2.5 mm."""

from __future__ import annotations

import argparse

from hybridpos.cli_options import add_config_options, config_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate the reference machine to the paper's uncompensated error",
        description="Search the bridge's first bending frequencies (vertical kept in ratio) so "
        "that the uncompensated mousehole at 21 m/min has a maximum TCP contour "
        "error of --target-mm (seed §2.5: 2.5 mm).",
    )
    add_config_options(p)
    p.add_argument("--target-mm", type=float, default=2.5, help="maximum contour error to reach (mm)")
    p.add_argument("--tolerance", type=float, default=0.02, help="relative tolerance on the target")
    p.add_argument("--write", action="store_true", help="write the frequencies into --config in place")
    p.set_defaults(func=handle)


def handle(args: argparse.Namespace) -> int:
    from hybridpos.calibration import calibrate, write_bridge_frequencies

    config = config_from_args(args)

    def progress(f_hz: float, error_m: float) -> None:
        print(
            f"  f_0x = {f_hz:8.3f} Hz -> uncompensated max contour error {error_m * 1e3:.3f} mm", flush=True
        )

    print(
        f"calibrating {args.config} to {args.target_mm:g} mm ± {args.tolerance:.0%} (mousehole, 21 m/min, "
        "strategy none)"
    )
    result = calibrate(config, target_m=args.target_mm * 1e-3, rel_tol=args.tolerance, progress=progress)
    print(f"plant.bridge.horizontal.frequency_hz: {result.horizontal_hz:.3f}")
    print(f"plant.bridge.vertical.frequency_hz: {result.vertical_hz:.3f}")
    print(f"uncompensated max contour error: {result.error_m * 1e3:.3f} mm")
    if args.write:
        write_bridge_frequencies(args.config, result.horizontal_hz, result.vertical_hz)
        print(f"written to {args.config}")
    return 0
