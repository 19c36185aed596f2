"""``rexarm sysid fit LOG... --out FITTED.toml``: the plant fitted to bridge logs (mujoco.sysid)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..dynamixel.profile import DEFAULT_PROFILE, load_profile
from ..errors import FileFormatError
from ..perception import load_calibration
from ..plant import load_plant
from ..workcell import HW_CALIBRATION, TWIN_CALIBRATION
from .common import write_text


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit the plant to bridge logs with mujoco.sysid; writes a plant file")
    p.add_argument("logs", nargs="+", metavar="LOG.h5", help="bridge logs (`rexarm sysid excite`, or --log)")
    p.add_argument("--out", required=True, metavar="FITTED.toml", help="the fitted plant file to write")
    p.add_argument("--model", metavar="FILE", help="plant file the fit starts from (default nominal)")
    p.add_argument(
        "--report", metavar="DIR", help="also write sysid's HTML report, its result files and plots here"
    )
    p.add_argument(
        "--calibration",
        help="calibration of the looks' camera (default: the twin's for logs of a "
        "virtual bus, hw/calibration/kinect.toml otherwise)",
    )
    p.add_argument(
        "--profile", default=str(DEFAULT_PROFILE), help="hardware profile the logs must match (servo ids)"
    )
    p.add_argument("--iterations", type=int, default=25, help="optimiser iterations at most (default 25)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..sysid.fit import FitParams, fit_plant, save_report
    from ..sysid.log import read_log

    out = Path(args.out)
    if not out.parent.resolve().is_dir():
        raise FileFormatError(f"{out}: folder {out.parent} does not exist")
    if args.iterations < 1:
        raise FileFormatError(f"--iterations must be >= 1, got {args.iterations}")
    ids = [j.id for j in load_profile(args.profile).joints]
    logs = [read_log(path, expected_ids=ids) for path in args.logs]
    base = load_plant(args.model)
    virtual = all("virtual bus" in log.backend for log in logs)
    cal_path = (
        Path(args.calibration) if args.calibration else (TWIN_CALIBRATION if virtual else HW_CALIBRATION)
    )
    cal = load_calibration(cal_path) if any(len(log.look_t_s) for log in logs) else None
    t0 = time.perf_counter()
    result = fit_plant(logs, base, cal, FitParams(max_iters=args.iterations))
    start = "nominal" if args.model is None else "--model"
    print(f"{'parameter':34} {start:>8} {'fitted':>9} {'95 % interval':>21}")
    for p in result.parameters:
        mark = "" if p.identified else f"   (not identified: kept at {start})"
        print(
            f"{p.name:34} {p.base:>8.4g} {p.fitted:>9.4g}  [{p.fitted - p.half_width:>8.4g}, {p.fitted + p.half_width:>8.4g}]{mark}"
        )
    before, after = result.rms_before_deg, result.rms_after_deg
    print(
        "rollout residual, RMS [deg]: " + ", ".join(f"{j} {before[j]:.3f} -> {after[j]:.3f}" for j in before)
    )
    if "look_rms_before_mm" in result.report:
        print(
            f"looks: hand position residual RMS {result.report['look_rms_before_mm']:.2f} -> "
            f"{result.report['look_rms_after_mm']:.2f} mm over {result.looks} looks"
        )
    if result.unidentified:
        print(f"not identified by these logs (kept at {start}): {', '.join(result.unidentified)}")
    header = (
        f"Fitted by `rexarm sysid fit` from {', '.join(str(log.path) for log in logs)} "
        f"({result.duration_s:.0f} s of log, {result.looks} looks), starting from {base.source}."
    )
    write_text(out, result.plant.dumps(header))
    print(f"wrote {out} in {time.perf_counter() - t0:.0f} s (use it as --plant or --model)")
    if args.report:
        files = save_report(result, args.report)
        print(f"report: {args.report} ({', '.join(f.name for f in files)})")
    return 0
