"""``pneusid simulate``: run a gains file's PFC-O on the model or the rig; print metrics."""

from __future__ import annotations

import argparse
from pathlib import Path

from pneusid.cli import _common as common
from pneusid.constants import ORIENTATIONS, STROKE_MM

__all__ = ["HELP", "register"]

HELP = "simulate a gains file's PFC-O controller and print the step metrics"

_LABELS = {
    "overshoot_percent": "overshoot", "rise_time_s": "rise time", "settling_time_s": "settling time",
    "steady_state_error_percent": "steady-state error", "iae_mm_s": "IAE", "ise": "ISE",
    "control_effort": "control effort", "peak_abs_u": "peak |u|",
    "u_sign_changes_settled": "u chatter (settled)", "u_rms_settled_pwm": "u RMS (settled)",
}

#: Exit status when the run completed but the rod did not reach the setpoint
#: (2 stays reserved for bad input).
EXIT_NOT_REACHED = 1


def register(subparsers) -> None:
    """Add the ``simulate`` subcommand to `subparsers` (argparse sub-parsers action)."""
    p = subparsers.add_parser(
        "simulate",
        help=HELP,
        description=(
            "Run the PFC-O controller of a gains JSON in closed loop against its own linear "
            "model or against the rig simulator (with a load case), for a single step (from rest "
            "at 0 mm, or from --start-mm), and print overshoot, rise and settling time, steady-state error, IAE (mm·s), "
            "ISE, control effort and the u chatter after settling (sign changes and RMS of u), "
            "each with the definition it used (pneusid.metrics.DEFAULT_METRIC_OPTIONS, the same as "
            "the load cases and the report). When the rod does not reach the setpoint (no rise, "
            "or never settles) it says so and exits with status 1. A gains file whose verdict is "
            "unsafe is refused unless --force-unsafe. --plot draws the run."
        ),
    )
    common.add_gains_option(p)
    p.add_argument("--step", type=float, default=100.0,
                   help="step size, mm, from --start-mm (negative steps down); the setpoint "
                        f"START + STEP must lie inside the 0..{STROKE_MM:g} mm stroke; default %(default)g")
    p.add_argument("--start-mm", type=float, default=None, metavar="MM",
                   help=f"rod position at t = 0, mm, 0..{STROKE_MM:g} (default: at rest at 0 mm); the "
                        "controller starts at that reading, as pfco_reset does on the target")
    p.add_argument("--plant", choices=("model", "rig"), default="model", help="plant (default model)")
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="rig file of --plant rig (pneusid rig calibrate); default: the shipped twin "
                        "calibrated to the paper's Tables 2-4")
    p.add_argument("--load-kg", type=float, default=0.0,
                   help=f"load on the rod, kg, 0..{common.MAX_LOAD_KG:g} (rig only)")
    p.add_argument("--orientation", choices=ORIENTATIONS, default="horizontal")
    common.add_duration_option(p, default=5.0, max_samples=common.MAX_SIMULATE_SAMPLES)
    p.add_argument("--seed", type=int, default=0, help="rig noise seed, an integer >= 0 (default 0)")
    p.add_argument("--log-dir", default=None, metavar="DIR",
                   help="also write the run as a new closed-loop log (+ manifest entry) into DIR")
    p.add_argument("--run-id", default=None, help="run id of the written log")
    common.add_force_unsafe_option(p, what="simulate")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="also draw the run (position and setpoint, command, chamber pressure) into FILE.png")
    common.add_json_option(p)
    p.set_defaults(func=_simulate)


def _check_load(args: argparse.Namespace) -> float:
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    load = v.real(args.load_kg, "--load-kg", minimum=0.0, maximum=common.MAX_LOAD_KG)
    if args.plant == "model" and load != 0.0:
        raise ParameterError(f"--load-kg must be 0 with --plant model (the linear model carries no load); "
                             f"got {load:g}; use --plant rig for a load case")
    return load


def _start_and_step(args: argparse.Namespace) -> tuple[float, float]:
    """(start, step) in mm: without --start-mm, the step from rest at 0 mm; with it, a step
    of either sign whose setpoint stays inside the stroke."""
    from pneusid import _validate as v
    from pneusid.errors import ParameterError

    if args.start_mm is None:
        return 0.0, common.step_mm(args.step)
    start = v.real(args.start_mm, "--start-mm", minimum=0.0, maximum=STROKE_MM)
    step = v.real(args.step, "--step")
    if step == 0.0:
        raise ParameterError("--step must not be 0 mm: a step of size 0 has no step metrics")
    if not 0.0 <= start + step <= STROKE_MM:
        raise ParameterError(f"--start-mm {start:g} with --step {step:g} puts the setpoint at {start + step:g} mm, "
                             f"outside the cylinder's 0..{STROKE_MM:g} mm stroke")
    return start, step


def _simulate(args: argparse.Namespace) -> int:
    from pneusid import _validate as v
    from pneusid._files import check_target
    from pneusid.logs import check_run_id, write_log
    from pneusid.metrics import DEFAULT_METRIC_OPTIONS, format_metric, reached_setpoint, run_step_metrics
    from pneusid.simulate import LinearPlant, closed_loop, single_step

    start, step = _start_and_step(args)
    load = _check_load(args)
    seed = v.seed(args.seed, "--seed")
    run_id = check_run_id(args.run_id or (f"sim-{args.plant}-{args.orientation}-{load:g}kg-"
                                          f"{step:g}mm").replace(".", "p"), "--run-id")
    log_path = None
    if args.log_dir is not None:  # refused before the run: only a new raw log may be written
        log_path = check_target(Path(args.log_dir) / f"{run_id}.csv", role="raw-log", name="--log-dir")
    plot_path = None if args.plot is None else check_target(args.plot, name="--plot")
    gains = common.read_gains_option(args.gains)
    duration = common.duration_s(args.duration, "--duration", ts_s=gains.design.ts_s,
                                 max_samples=common.MAX_SIMULATE_SAMPLES)
    if args.rig is not None and args.plant != "rig":
        from pneusid.errors import ParameterError

        raise ParameterError(f"--rig {args.rig} needs --plant rig; got --plant {args.plant}")
    if args.plant == "model":
        plant = LinearPlant(gains.model, u_limit=gains.u_limit)
    else:
        from pneusid.rig import PAPER_TWIN_FILE, Rig

        from pneusid.ident.modelfile import require_rig_output_unit

        require_rig_output_unit(gains.model.output_unit, f"--gains {args.gains}", doing="the rig twin")
        from pneusid.fitness import twin_mismatch

        reason = twin_mismatch(gains, args.rig)
        if reason is not None:
            from pneusid.errors import ParameterError

            raise ParameterError(
                f"--gains {args.gains} cannot run on --rig {args.rig or PAPER_TWIN_FILE}: {reason}; design for the "
                "rig's sample time and command (identify and design on its logs) or calibrate a twin of the "
                "plant the design is for")
        plant = Rig.from_file(args.rig or PAPER_TWIN_FILE, seed=seed)
    r = single_step(step, duration_s=duration, ts_s=plant.ts_s, initial_mm=start)
    if not args.force_unsafe:
        from pneusid.gains import refuse_unsafe

        refuse_unsafe(gains, what="simulate it", force="--force-unsafe")
    controller = gains.controller(allow_unsafe=args.force_unsafe)
    # From a start other than rest at 0 mm the controller starts at the first reading, as the
    # target's pfco_reset(position) does; from 0 mm its zero start is that same state.
    log = closed_loop(controller, plant, r, initial_position_mm=start, load_kg=load,
                      orientation=args.orientation, run_id=run_id, seed=seed,
                      reset_at_reading=args.start_mm is not None)
    options = DEFAULT_METRIC_OPTIONS
    m = run_step_metrics(log, options=options)  # as the load cases and the report measure a run
    written = None if log_path is None else write_log(log_path, log.data, log.entry)
    if plot_path is not None:
        from pneusid.runplot import write_closed_loop_figure  # matplotlib only when a plot is asked for

        plot_path = write_closed_loop_figure(
            log, plot_path, title=f"{args.plant}, {args.orientation}, {load:g} kg: {start:g} -> {start + step:g} mm")
    reached = reached_setpoint(m.rise_time_s, m.settling_time_s)
    final_mm = float(log.position_mm[-1])
    if args.json:
        common.print_json({
            "gains": str(args.gains), "plant": args.plant, "step_mm": step, "start_mm": start,
            "load_kg": load, "orientation": args.orientation,
            "duration_s": duration, "metrics": m.as_dict(), "metric_options": options.as_dict(),
            "sensor_faults": len(controller.faults),
            "setpoint_clamps": controller.n_setpoint_clamps,
            "reached_setpoint": reached, "final_position_mm": final_mm,
            "verdict": gains.verdict.status,
            "log": written, "plot": None if plot_path is None else str(plot_path),
        })
        return 0 if reached else EXIT_NOT_REACHED
    print(f"{'offset-free PFC-O' if gains.offset_free else 'PFC-O'} of {args.gains} on the {args.plant} ({args.orientation}, {load:g} kg): "
          f"{step:g} mm step from {start:g} mm, {duration:g} s")
    if not gains.safe:
        print("  UNSAFE design (simulated with --force-unsafe): " + "; ".join(gains.verdict.reasons))
    for metric, label in _LABELS.items():
        print(f"  {label:<20} {format_metric(metric, getattr(m, metric), options=options)}")
    if controller.faults:
        print(f"  {'sensor faults':<20} {len(controller.faults)} (commanded 0 each time)")
    if controller.n_setpoint_clamps:
        from pneusid.controllers import SETPOINT_MARGIN_MM, setpoint_range_mm

        lo, hi = setpoint_range_mm(controller.stroke_mm)
        print(f"  {'setpoint clamped':<20} into {lo:g}..{hi:g} mm (the stroke less {SETPOINT_MARGIN_MM:g} mm at each "
              f"end) in {controller.n_setpoint_clamps} samples: the rod is never driven onto a stop")
    if written is not None:
        print(f"  log written to {written}")
    if plot_path is not None:
        print(f"  plot written to {plot_path}")
    if not reached:
        hi = 100 * options.rise_limits[1]
        what = (f"never reached {hi:g} % of the step" if m.rise_time_s != m.rise_time_s
                else f"never settled in the ±{100 * options.settling_threshold:g} % band")
        print(f"NOT REACHED: the rod {what}: it ended at {final_mm:.2f} mm for a setpoint of {start + step:g} mm "
              f"after {duration:g} s (steady-state error "
              f"{format_metric('steady_state_error_percent', m.steady_state_error_percent, definition=False)})")
        return EXIT_NOT_REACHED
    return 0
