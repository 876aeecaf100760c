"""pneusid: from raw pneumatic-rig logs to an identified model, a tuned PFC-O
controller, and exported gains (after Osman et al., Arab J Sci Eng 2015).

One namespace, as python-control's ``control.tf``: ``pneusid.read_log``,
``pneusid.arx``, ``pneusid.design_pfc``, ``pneusid.design_gains``,
``pneusid.write_c_header``, ``pneusid.Rig``, ... Each public name of the stage modules
below is reachable here, and its module is imported on first use (PEP 562), so
``import pneusid`` and ``pneusid --help`` load none of numpy, scipy or python-control.
A few names mean different things in different modules (``simulate``, also a module;
the file-format ``FORMAT`` and ``VERSION``): those stay with their module
(:data:`AMBIGUOUS`). Every module is reachable as an attribute too
(``pneusid.loadcases.compare_designs``).

Stages, one module or subpackage each: ``logs`` (raw experiment logs) → ``excitation``
(continuous-step design, PWM comparator) → ``ident`` (ARX, OE, Hammerstein, NARX,
validation, the verdict, the model file) → ``pfc`` / ``observer`` (design) → ``gate``
(the design gate, ``check_design``) → ``robustness`` (margins, Ms) → ``controllers``
(runtime objects) → ``tuning`` (λ/n1 grid, robust tuning) → ``simulate`` / ``metrics``
→ ``loadcases`` / ``montecarlo`` (the paper's load cases and tables in ``cases``, load-case
runs, parameter draws on an executor or a Dask cluster) → ``gains`` (JSON export), ``planfile`` (the excitation plan for a DAQ or a target), ``codegen`` (C headers; ``ccheck`` compiles and checks
it with ``cbuild``) → ``report`` and ``pipeline``
(the notebooks, run headless). ``rig`` is the simulated stand-in for a real DAQ
(``rig.batch`` many of them at once), which ``calibration`` fits to logs or to the paper's
tables. Shared by the stages: ``model`` (the one model type and its conversion to
python-control), ``law`` (the PFC-O law of one sample, which the runtime, the batch
kernel and the C header follow), ``constants``, ``_validate`` (one converter per kind
of argument) and ``errors``.
"""

import importlib as _importlib

#: Public names of the package, by the module that defines (or re-exports) them.
_EXPORTS = {
    "pneusid.logs": (
        "KINDS", "SOURCES", "PLAUSIBLE_RANGES", "Provenance", "ManifestEntry",
        "RunLog", "make_frame", "read_log", "write_log", "read_manifest", "find_run",
        "check_run_id", "entry_to_dict", "entry_from_dict"
    ),
    "pneusid.excitation": (
        "GUARD_CODES", "StrokeGuard", "GuardedPlayer", "run_guarded", "ExcitationDesign",
        "continuous_step", "prbs", "predicted_position", "comparator", "comparator_duties",
        "pwm_states", "pwm_time_grid"
    ),
    "pneusid.ident": (
        "IdData", "UNITS", "TIME_UNITS", "read_data", "read_csv_data", "read_mat_data", "read_tdms_data", "from_log", "Trend", "regressor_matrix", "predict",
        "DEFAULT_MAX_LAG", "RESID_CONFIDENCE", "Figures", "InformationCriteria", "ResidualTest",
        "figures_of", "fit_percent", "information_criteria", "polynomial_figures", "resid",
        "IdentifiedModel", "ArxResult", "arx", "arxstruc", "selstruc", "delayest", "OeResult", "oe",
        "LINEAR_BLOCKS", "HammersteinResult", "hammerstein", "FrictionResult", "friction_integrator",
        "CRITERIA", "NarxResult", "narx", "StepVelocity", "assess", "step_velocity", "FIT_ACCEPT_PERCENT", "FIT_REJECT_PERCENT",
        "RESIDUAL_EFFECT_PERCENT", "RELATIVE_STD_LIMIT", "CONDITION_LIMIT", "STATUSES", "Check",
        "Verdict", "judge", "READABLE_VERSIONS", "ModelFile", "PAPER_EQ1", "figures_to_dict",
        "orders_of", "read_model", "write_model", "model_to_dict", "RIG_OUTPUT_UNIT", "require_rig_output_unit", "RIG_INPUT_UNIT",
        "require_rig_input_unit",
        "compare", "compare_figure", "resid_figure",
        "pole_zero_figure", "write_plots", "PLOT_FILES", "SsResult", "N4sidEstimate", "n4sid", "ss"
    ),
    "pneusid.model": (
        "STRUCTURES", "Offsets", "InputNonlinearity", "PolynomialModel", "ComposedModel",
        "as_model", "polynomials", "check_discrete_siso"
    ),
    "pneusid.pfc": (
        "FORMS", "MAX_HORIZON", "PAPER_EQ1_CLOSED_LOOP_POLES", "PfcDesign", "PfcGains", "realize",
        "prediction_matrices", "pfc_gains", "checked_law", "closed_loop_poles", "lam_value", "check_lam", "check_horizon",
        "design_pfc", "MAX_STATES", "model_states", "check_order"
    ),
    "pneusid.observer": (
        "ObserverDesign", "design_observer", "design_disturbance_observer", "PAPER_OBSERVER_POLES",
        "DEFAULT_DISTURBANCE_POLE"
    ),
    "pneusid.gate": (
        "DEFAULT_LAM_TOLERANCE", "DEFAULT_MAX_RINGING_MODULUS", "DEFAULT_MIN_DELAY_MARGIN_SAMPLES",
        "VERDICTS", "DesignVerdict", "ringing", "check_design"
    ),
    "pneusid.fitness": (
        "DEFAULT_STEP_MM", "DEFAULT_DURATION_S", "CaseFitness", "LoadCaseVerdict", "check_load_cases",
        "twin_of", "twin_mismatch", "NO_WORSE_IAE_RATIO", "NO_WORSE_ESS_POINTS", "NO_WORSE_DRAWS", "FeatureCost", "features_text",
        "plain_of", "compare_with_plain"
    ),
    "pneusid.robustness": (
        "LOOPS", "MS_GUIDELINE", "Margins", "loop_transfer", "margins", "sensitivity_peak",
        "delay_margin", "loop_robustness", "design_margins"
    ),
    "pneusid.controllers": (
        "InputCompensation", "PIController", "PFCController", "PFCOController",
        "closed_loop_matrices", "DISCRETISATIONS", "ANTI_WINDUP", "STATE_SOURCES",
        "DEFAULT_MAX_SPEED_MM_S", "STROKE_SENSOR_MARGIN_MM", "SETPOINT_MARGIN_MM", "FROZEN_COMMAND_PWM",
        "FROZEN_TOLERANCE_MM", "FROZEN_SAMPLES", "DEFAULT_STROKE_MM", "sensor_range_mm", "setpoint_range_mm"
    ),
    "pneusid.faults": ("FAULT_KINDS", "SensorFault"),
    "pneusid.tuning": (
        "DEFAULT_LAM_VALUES", "RULES", "OBJECTIVES", "evaluate", "tune_grid", "select", "rank",
        "objective_values", "optimise", "OptimiseResult", "ROBUST_REFUSED_PENALTY_MM_S",
        "ROBUST_LAM_BOUNDS", "ROBUST_OBSERVER_POLE_BOUNDS", "ROBUST_DISTURBANCE_POLE_BOUNDS",
        "ROBUST_HOLD_BAND_BOUNDS", "robust_observer_poles", "RobustSettings", "RobustProgress",
        "RobustResult", "robust", "ROBUST_TARGETS", "robust_targets", "ROBUST_CHATTER_REFERENCE"
    ),
    "pneusid.simulate": (
        "LinearPlant", "BatchRun", "single_step", "multi_step", "closed_loop", "pfco_batch",
        "MULTI_STEP_LEVELS_MM", "NOMINAL_P1_MPA"
    ),
    "pneusid.runplot": ("closed_loop_figure", "write_closed_loop_figure"),
    "pneusid.metrics": (
        "MetricOptions", "DEFAULT_METRIC_OPTIONS", "METRIC_UNITS", "METRIC_DECIMALS", "StepMetrics",
        "step_metrics", "batch_step_metrics", "run_step_metrics", "multistep_metrics", "find_steps",
        "round_metric", "format_metric", "reached_setpoint"
    ),
    "pneusid.cases": (
        "PAPER_INDICES", "PAPER_TABLE2", "PAPER_TABLE3_HORIZONTAL", "PAPER_TABLE4_VERTICAL",
        "LOADS_KG", "LoadCase", "LOAD_CASES", "paper_indices"
    ),
    "pneusid.loadcases": (
        "PROFILES", "METRIC_OPTIONS", "LoadCaseResult", "run_load_cases", "run_pi_baseline", "loading_effects", "run_id", "write_runs",
        "compare_designs", "OFFSET_FREE_TARGETS", "offset_free_targets", "target_rates"
    ),
    "pneusid.montecarlo": (
        "DISTRIBUTIONS", "ParameterSpread", "DEFAULT_SPREADS", "Scenario", "ScenarioSet",
        "BatchClosedLoop", "closed_loop_batch", "Chunk", "Evaluation", "evaluate_scenarios", "DEFAULT_CHUNK_SIZE",
        "MAX_DRAWS", "SCHEDULER_PROBE_TIMEOUT_S", "scheduler_address", "executor_for", "FullCommand",
        "full_command"
    ),
    "pneusid.gains": (
        "FORMAT_VERSION", "READ_VERSIONS", "Gains", "build_gains", "design_gains", "write_gains",
        "read_gains", "gains_schema", "gains_verdict", "refuse_unsafe", "as_gains"
    ),
    "pneusid.codegen": (
        "REALS", "FAULT_CODES", "TEMPLATE", "EXCITATION_TEMPLATE", "c_header", "write_c_header",
        "excitation_header"
    ),
    "pneusid.planfile": (
        "PLAN_FORMAT", "PLAN_VERSION", "PlanFile", "PlanPaths", "plan_paths", "write_plan",
        "read_plan"
    ),
    "pneusid.ccheck": (
        "TOLERANCES", "CompiledController", "CompiledExcitation", "ScenarioCheck",
        "ControllerCheck", "SCENARIOS", "check_controller"
    ),
    "pneusid.reproduction": (
        "DERIVED", "PAPER_LAM", "PAPER_N1", "PAPER_PI_KP", "PAPER_PI_KI", "TABLE1_STEP_MM",
        "TABLE1_DURATION_S", "PAPER_TABLE1", "TABLE1_TOLERANCES", "POLE_TOLERANCE", "Reproduction",
        "paper_reproduction"
    ),
    "pneusid.rig": (
        "Rig", "RigParameters", "Measurement", "Plant", "Trajectory", "parameters_hash",
        "SIMULATOR_VERSION", "VALVE_MODES", "PAPER_TWIN_FILE", "RigFile", "paper_twin", "read_rig",
        "write_rig"
    ),
    "pneusid.calibration": (
        "CALIBRATABLE", "DEFAULT_LOG_WEIGHTS", "PAPER_TARGET_INDICES", "CalibrationResult",
        "TargetCheck", "calibrate", "check_paper_targets", "calibrate_to_indices", "judge_calibration", "paper_gains",
        "paper_targets", "parse_bounds", "replay_log"
    ),
    "pneusid.constants": (
        "PWM_LIMIT", "DUTY_MAX", "ORIENTATIONS", "STROKE_MM", "TS_S", "REQUIRED_COLUMNS",
        "CLOSED_LOOP_COLUMNS", "MEASURED_COLUMNS", "OPTIONAL_MEASURED_COLUMNS", "MANIFEST_NAME", "MANIFEST_FORMAT",
        "MANIFEST_VERSION"
    ),
    "pneusid.tuner": (
        "TunerSettings", "TunerResult", "Tuner", "TunerFigure", "tune", "tuner_grid", "grid_choices", "tuner_figure",
        "write_tuned_gains",
        "write_tuned_header"
    ),
    "pneusid.tunerpanel": ("APP_NOTEBOOK", "APP_ENV", "TunerPanel", "tuner_panel", "app_panel"),
    "pneusid.errors": (
        "PneusidError", "ParameterError", "ParameterTypeError", "LogFormatError", "ManifestError",
        "ExcitationError", "IdentificationError", "ModelFormatError", "RigParameterError",
        "RigFileError", "DesignError", "UnsafeDesignError", "GainsFormatError", "OutputPathError",
        "PipelineError", "CodegenError", "SensorFaultWarning"
    ),
}
#: Names that mean different things in different modules, or that name a module: reach them
#: through their module (``pneusid.ident.simulate``, ``pneusid.gains.FORMAT``, ...).
AMBIGUOUS = frozenset({"simulate", "FORMAT", "VERSION"})
#: Modules and subpackages reachable as attributes (``pneusid.loadcases``), imported on first use.
_SUBMODULES = frozenset({
    "faults",
    "calibration", "cases", "cbuild", "ccheck", "checkrun", "cli", "codegen", "constants", "controllers", "errors", "excitation", "fitness", "gains", "gate", "ident", "identify", "law",
    "loadcases", "logs", "metrics", "model", "modelfile", "montecarlo", "nbstrip", "observer", "pfc", "pipeline", "planfile", "poles",
    "report", "reproduction", "rig", "robustness", "runplot", "runstore", "simulate", "tuner", "tunerpanel", "tuning",
})

_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = ["__version__", *_MODULE_OF]


def __getattr__(name: str):
    """Import the module of a public name on first use, and keep the name (PEP 562)."""
    if name in _MODULE_OF:
        value = getattr(_importlib.import_module(_MODULE_OF[name]), name)
    elif name in _SUBMODULES:
        value = _importlib.import_module(f"{__name__}.{name}")
    elif name == "__version__":
        # importlib.metadata and the look-up cost more than everything else `import pneusid`
        # does: paid by the caller that asks (the CLI's --version, a written file's provenance)
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("pneusid")
        except PackageNotFoundError:  # running from a source tree that is not installed
            value = "0.0.0+unknown"
    else:
        hint = f"; it means different things in different modules: use pneusid.<module>.{name}" \
            if name in AMBIGUOUS else ""
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}{hint}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__, *_SUBMODULES})
