"""``pneusid excite``: design the continuous-step excitation and write it for a DAQ or a target."""

from __future__ import annotations

import argparse

from pneusid.cli import _common as common

__all__ = ["HELP", "register"]

HELP = "design the continuous-step excitation; write it as CSV, JSON and a C99 header with a stroke guard"

#: Longest plan, s: ten times the shipped identification runs' 70 s.
_MAX_DURATION_S = 700.0


def register(subparsers) -> None:
    """Add the ``excite`` subcommand to `subparsers` (argparse sub-parsers action)."""
    from pneusid.constants import ORIENTATIONS

    p = subparsers.add_parser(
        "excite",
        help=HELP,
        description=(
            "Design the paper's continuous-step excitation (fig. 3: +-255 and 0 PWM runs, the positive "
            "ones longer) from the rod's speeds -- measured on a twin with pilot strokes (--rig) or given "
            "(--speeds) -- and write PLAN.csv (time_s, u_pwm), PLAN.json (the runs, the guard, the "
            "design) and PLAN.h, the C99 header a target runs: the plan with a stroke guard in the loop "
            "that switches to full command toward the middle whenever the measured position leaves a "
            "band inside the stroke, so no plan reaches an end stop. With --rig the plan is also played "
            "on that twin, open loop and guarded, and the samples at a stop are counted."
        ),
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--rig", metavar="RIG.json",
                     help="measure the speeds on this twin (pneusid rig calibrate), at --load-kg/--orientation")
    src.add_argument("--speeds", type=float, nargs=2, metavar=("EXT", "RET"),
                     help="rod speed at +255 (extension) and at -255 (retraction), mm/s, as measured on the rig")
    common.add_output_option(p, metavar="PLAN", default=None,
                             help="stem of the files written: PLAN.csv, PLAN.json, PLAN.h (required)")
    p.add_argument("--duration", type=float, default=70.0,
                   help=f"length of the plan, s (default %(default)g; at most {_MAX_DURATION_S:g})")
    p.add_argument("--seed", type=int, default=0, help="seed of the run lengths, an integer >= 0 (default 0)")
    p.add_argument("--start-mm", type=float, default=100.0,
                   help="where the rod starts, mm (default %(default)g: mid-stroke)")
    p.add_argument("--load-kg", type=float, default=0.0,
                   help=f"load case of the pilot strokes and of the playback on --rig, kg, 0..{common.MAX_LOAD_KG:g}")
    p.add_argument("--orientation", choices=ORIENTATIONS, default="horizontal")
    p.add_argument("--plan-margin", type=float, default=20.0, metavar="MM",
                   help="distance from each stop the plan's predicted position keeps, mm (default %(default)g)")
    p.add_argument("--guard-margin", type=float, default=15.0, metavar="MM",
                   help="the guard's band is the stroke less this on each side, mm (default %(default)g)")
    p.add_argument("--release", type=float, default=10.0, metavar="MM",
                   help="a centring move ends this far back inside the band, mm (default %(default)g)")
    p.add_argument("--prefix", default="exc", help="C identifier prefixing every name of PLAN.h (default %(default)s)")
    p.set_defaults(func=_excite)


def _excite(args: argparse.Namespace) -> int:
    from pneusid import _validate as v
    from pneusid.constants import STROKE_MM, TS_S
    from pneusid.errors import ParameterError

    if args.output is None:
        raise ParameterError("-o PLAN is required: the stem of PLAN.csv, PLAN.json and PLAN.h")
    from pneusid.planfile import plan_paths

    paths = plan_paths(args.output)
    for path in (paths.csv, paths.json, paths.header):
        common.output_path(str(path), "-o")  # refused before any work
    load = v.real(args.load_kg, "--load-kg", minimum=0.0, maximum=common.MAX_LOAD_KG)
    seed = v.seed(args.seed, "--seed")
    from pneusid.excitation import StrokeGuard, continuous_step

    rig = None
    if args.rig is not None:
        from pneusid.rig import Rig
        from pneusid.rig.experiments import SHIPPED_VALVE_MODE, measure_speeds

        rig = Rig.from_file(args.rig, valve_mode=SHIPPED_VALVE_MODE)
        speeds = measure_speeds(rig, load_kg=load, orientation=args.orientation)
        ts_s, stroke = rig.ts_s, rig.params.stroke_mm
        origin = f"measured on {args.rig} at {load:g} kg {args.orientation} (pilot strokes of 0.4 s)"
    else:
        if load != 0.0 or args.orientation != "horizontal":
            raise ParameterError("--load-kg and --orientation need --rig (the twin the speeds are measured on)")
        speeds = (v.positive(args.speeds[0], "--speeds EXT"), v.positive(args.speeds[1], "--speeds RET"))
        ts_s, stroke = TS_S, STROKE_MM
        origin = "given (--speeds)"
    duration = common.duration_s(args.duration, "--duration", ts_s=ts_s,
                                 max_samples=round(_MAX_DURATION_S / ts_s))
    n = round(duration / ts_s)
    start = v.real(args.start_mm, "--start-mm")
    guard = StrokeGuard(stroke_mm=(0.0, stroke), margin_mm=v.real(args.guard_margin, "--guard-margin"),
                        release_mm=v.real(args.release, "--release"))
    design = continuous_step(n, ts_s=ts_s, ratio=speeds[1] / speeds[0], max_speed_mm_s=speeds,
                             start_mm=start, stroke_mm=(0.0, stroke),
                             margin_mm=v.real(args.plan_margin, "--plan-margin"), seed=seed,
                             first_level=1 if start <= stroke / 2 else -1)
    from pneusid.planfile import write_plan

    about = (f"speeds {speeds[0]:.1f} / {speeds[1]:.1f} mm/s {origin}; ratio {design.ratio:.3f}; "
             f"seed {seed}; start {start:g} mm")
    write_plan(paths.json, design, guard=guard, prefix=args.prefix, about=about,
               design_notes={"speeds_from": origin, "load_kg": load, "orientation": args.orientation})
    print(f"continuous-step plan: {n} samples at Ts = {ts_s:g} s ({n * ts_s:g} s), {len(design.run_levels)} runs; "
          f"speeds {speeds[0]:.1f} mm/s extending, {speeds[1]:.1f} mm/s retracting ({origin}), "
          f"ratio {design.ratio:.3f}; {design.n_shortened} runs shortened and {design.n_flipped} reversed to "
          f"keep the predicted position in {design.band_mm[0]:g}..{design.band_mm[1]:g} mm")
    print(f"stroke guard: band {guard.band_mm[0]:g}..{guard.band_mm[1]:g} mm, centring at "
          f"+-{guard.amplitude:g} PWM until {guard.release_band_mm[0]:g} / {guard.release_band_mm[1]:g} mm, "
          f"valves shut on a reading outside {guard.sensor_range_mm[0]:g}..{guard.sensor_range_mm[1]:g} mm")
    if rig is not None:
        _playback(rig, design, guard, load, args.orientation, args.rig)
    print(f"written: {paths.csv} (time_s, u_pwm: open loop, no guard), {paths.json} (runs, guard, design), "
          f"{paths.header} (the plan with the guard in the loop, for the target)")
    return 0


def _playback(rig, design, guard, load: float, orientation: str, name: str) -> None:
    """Print the samples at a stop of the plan played on the twin, open loop and guarded."""
    import numpy as np

    from pneusid.excitation import run_guarded

    def at_stop(y) -> int:
        y = np.asarray(y)
        lo, hi = guard.stroke_mm
        return int(((y < lo + 2.0) | (y > hi - 2.0)).sum())

    kw = dict(load_kg=load, orientation=orientation)
    open_loop = rig.run(design.u_pwm, kind="identification", run_id="plan", position_mm=design.start_mm, **kw)
    guarded = run_guarded(design, rig, guard=guard, position_mm=design.start_mm, **kw)
    n_guarded = int((guarded.data["guarded"] > 0).sum())
    print(f"on {name} at {load:g} kg {orientation}: samples at a stop (< 2 mm from either end): "
          f"{at_stop(open_loop.data['position_mm'])} of {len(design)} played open loop (PLAN.csv), "
          f"{at_stop(guarded.data['position_mm'])} with the guard (PLAN.h; {n_guarded} samples guarded)")
