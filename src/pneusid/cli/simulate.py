"""``pneusid simulate``: run a gains file's PFC-O on the model or the rig; print metrics."""

from __future__ import annotations

import argparse
import json

__all__ = ["register"]


def register(subparsers) -> None:
    """Add the ``simulate`` subcommand to `subparsers` (argparse sub-parsers action)."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a gains file's PFC-O controller and print the step metrics",
        description=(
            "Run the PFC-O controller of a gains JSON in closed loop against its own linear "
            "model or against the rig simulator (with a load case), for a single step, and "
            "print overshoot, rise and settling time (10-90 %%, 2 %%), steady-state error, "
            "IAE (mm·s), ISE and control effort."
        ),
    )
    p.add_argument("--gains", required=True, metavar="GAINS.json", help="gains JSON (pneusid design)")
    p.add_argument("--step", type=float, default=100.0, help="step size, mm (default 100)")
    p.add_argument("--plant", choices=("model", "rig"), default="model", help="plant (default model)")
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="rig file of --plant rig (pneusid rig calibrate); default: the shipped twin "
                        "calibrated to the paper's Tables 2-4")
    p.add_argument("--load-kg", type=float, default=0.0, help="load on the rod, kg (rig only)")
    p.add_argument("--orientation", choices=("horizontal", "vertical"), default="horizontal")
    p.add_argument("--duration", type=float, default=5.0, help="simulated time, s (default 5)")
    p.add_argument("--seed", type=int, default=0, help="rig noise seed (default 0)")
    p.add_argument("--log-dir", default=None, metavar="DIR",
                   help="also write the run as a closed-loop log (+ manifest) into DIR")
    p.add_argument("--run-id", default=None, help="run id of the written log")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pneusid.gains import read_gains
    from pneusid.logs import write_log
    from pneusid.metrics import step_metrics
    from pneusid.modelfile import ModelFile
    from pneusid.simulate import LinearPlant, closed_loop, single_step

    gains = read_gains(args.gains)
    if args.rig is not None and args.plant != "rig":
        from pneusid.errors import ParameterError

        raise ParameterError(f"--rig {args.rig} needs --plant rig; got --plant {args.plant}")
    if args.plant == "model":
        model = ModelFile(a=gains.model_a, b=gains.model_b, ts_s=gains.model_ts_s)
        plant = LinearPlant(model, u_limit=gains.u_limit)
    else:
        from pneusid.rig import PAPER_TWIN_FILE, Rig

        plant = Rig.from_file(args.rig or PAPER_TWIN_FILE, seed=args.seed)
    run_id = args.run_id or (f"sim-{args.plant}-{args.orientation}-{args.load_kg:g}kg-"
                             f"{args.step:g}mm").replace(".", "p")
    r = single_step(args.step, duration_s=args.duration, ts_s=plant.ts_s)
    controller = gains.controller()
    log = closed_loop(controller, plant, r, load_kg=args.load_kg,
                      orientation=args.orientation, run_id=run_id, seed=args.seed)
    m = step_metrics(log.time_s, log.position_mm, r_final=args.step, u=log.u_pwm)
    written = None
    if args.log_dir is not None:
        written = write_log(Path(args.log_dir) / log.entry.file, log.data, log.entry)
    if args.json:
        print(json.dumps({
            "gains": str(args.gains), "plant": args.plant, "step_mm": args.step,
            "load_kg": args.load_kg, "orientation": args.orientation,
            "duration_s": args.duration, "metrics": m.as_dict(),
            "sensor_faults": len(controller.faults),
            "log": None if written is None else str(written),
        }, indent=2))
        return 0
    print(f"PFC-O of {args.gains} on the {args.plant} ({args.orientation}, {args.load_kg:g} kg): "
          f"{args.step:g} mm step, {args.duration:g} s")
    print(f"  overshoot            {m.overshoot_percent:.3g} %")
    print(f"  rise time (10-90 %)  {m.rise_time_s:.3g} s")
    print(f"  settling time (2 %)  {m.settling_time_s:.3g} s")
    print(f"  steady-state error   {m.steady_state_error_percent:.3g} %")
    print(f"  IAE                  {m.iae_mm_s:.4g} mm·s")
    print(f"  ISE                  {m.ise:.4g} mm²·s")
    print(f"  control effort       {m.control_effort:.4g} PWM·s (peak |u| {m.peak_abs_u:.4g})")
    if controller.faults:
        print(f"  sensor faults        {len(controller.faults)} (commanded 0 each time)")
    if written is not None:
        print(f"  log written to {written}")
    return 0
