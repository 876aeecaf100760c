"""Run the ordered notebooks headless and assemble the report (``make run``).

The notebooks are the pipeline: ``01_excitation`` … ``05_paper_reproduction``, run
in the order of their numeric prefix. Each reads its inputs (the raw-log folder and
the report folder) from the environment variables :data:`ENV_DATA_DIR` and
:data:`ENV_REPORT_DIR` in its first cell, so the same notebook runs in JupyterLab
(defaults: the shipped logs, ``reports/``), under nbval, and here.

Gates. After each notebook the pipeline reads what it wrote: a model file
whose identification verdict is ``reject`` (``model.json`` ``"verdict"``)
or a gains file whose design verdict is ``unsafe``
(:func:`pneusid.gate.check_design`) stops the run at that notebook with a
:class:`~pneusid.errors.PipelineError` naming the stage and the reasons (the
report written so far says the same, in red); with ``keep_going`` the run
finishes, the notebooks are told so (:data:`ENV_KEEP_GOING`: notebook 03 then
writes the refused design marked unsafe, 04 runs it) and every page carries a
red "not fit for the target" banner. Nothing unsafe reaches a C header either
way (``pneusid.codegen`` refuses it).

Pages. Each notebook is exported twice: ``notebooks/NN_name.html`` without the
code (nbconvert's ``exclude_input``, the document to read) and
``notebooks/NN_name.code.html`` with it, both self-contained (no script or font
from the network) and linking back to ``index.html``.

Every file is written atomically (``pneusid._files``): an interrupted run leaves
the previous report files whole, never a half-written one. The report folder
may not lie inside a data folder (:func:`pneusid._files.check_output_folder`),
and every parameter override is checked against the notebook's parameters cell
before the first notebook runs.
"""

from __future__ import annotations

import ast
import contextlib
import copy
import html as _html
import importlib
import os
import re
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Mapping

from pneusid import _validate as v
# nbformat validates each notebook with jsonschema: imported from here first, jsonschema skips
# the IRI grammar no notebook schema uses (a second or more in the parent of the kernels).
from pneusid._jsonschema import jsonschema as _jsonschema  # noqa: F401
from pneusid._files import atomic_write_text, check_output_folder
from pneusid.errors import PipelineError
from pneusid.report import GAINS_FILE, HEADER_FILE, MODEL_FILE, model_verdict, write_index

__all__ = [
    "ENV_DATA_DIR",
    "ENV_REPORT_DIR",
    "ENV_RIG_FILE",
    "ENV_KEEP_GOING",
    "ENV_HEADLESS",
    "KERNEL_BLAS_THREADS",
    "NOTEBOOK_GLOB",
    "NOTEBOOK_TOOLING",
    "SIDE_NOTEBOOKS",
    "DATA_RUN_PARAMETERS",
    "check_data_runs",
    "GateFinding",
    "SharedKernel",
    "default_notebooks_dir",
    "default_data_dir",
    "NotebookRun",
    "PipelineResult",
    "find_notebooks",
    "notebook_parameters",
    "require_notebook_tooling",
    "run_notebook",
    "run_pipeline",
]

ENV_DATA_DIR = "PNEUSID_DATA_DIR"
ENV_REPORT_DIR = "PNEUSID_REPORT_DIR"
#: The rig JSON the load cases run on (empty: the shipped twin, pneusid.rig.PAPER_TWIN_FILE).
ENV_RIG_FILE = "PNEUSID_RIG_FILE"
#: "1" when the pipeline runs with keep_going: the notebooks then finish on a
#: rejected model or an unsafe design (marked so) instead of stopping.
ENV_KEEP_GOING = "PNEUSID_KEEP_GOING"
#: "1" when the pipeline runs the notebooks for the static report: a live widget (the tuner)
#: is not built there, since no frontend will ever talk to it and nbclient waits on its comms.
ENV_HEADLESS = "PNEUSID_HEADLESS"
NOTEBOOK_GLOB = "[0-9][0-9]_*.ipynb"

#: Notebooks that write no file a gate checks and read no file of the chain's notebooks but
#: (for some) that of one of them, named here: the excitation design and the reproduction of
#: the paper on its own eq. (1) read none, robust tuning reads the model and the design of
#: 03 (and of 02 before it). ``run_pipeline(jobs=2)`` runs them in a second kernel beside
#: the chain 02 -> 03 -> 04 -> 06, each of which reads what the one before wrote; one that
#: names a chain notebook starts once that notebook has run and its gates let the run go on.
SIDE_NOTEBOOKS = {"01_excitation": None, "05_paper_reproduction": None, "07_robust_tuning": "03_pfc_o_tuning"}

# Where the package lives in a source checkout: src/pneusid/ -> the repository.
_REPO = Path(__file__).resolve().parents[2]


def default_notebooks_dir() -> Path:
    """The repository's ``notebooks/``, located from the package (not the current folder)."""
    return _REPO / "notebooks"


def default_data_dir() -> Path:
    """The shipped logs, ``data/experiments`` of the repository, located from the package."""
    return _REPO / "data" / "experiments"


@dataclass(frozen=True)
class GateFinding:
    """A stage whose output is not fit for the target.

    Attributes
    ----------
    stage : str
        The notebook that wrote it (e.g. ``"02_identification"``).
    what : str
        ``"model"`` (identification verdict reject) or ``"design"`` (design verdict unsafe).
    reasons : tuple of str
    """

    stage: str
    what: str
    reasons: tuple

    def sentence(self) -> str:
        """One line: stage, what, reasons."""
        label = {"model": "the identified model is rejected", "design": "the design is unsafe"}[self.what]
        return f"{self.stage}: {label}: " + ("; ".join(self.reasons) or "no reasons given")


@dataclass(frozen=True)
class NotebookRun:
    """One executed notebook: its name, wall time and the HTML written for it."""

    name: str
    seconds: float
    html_path: Path
    code_html_path: Path | None = None


@dataclass(frozen=True)
class PipelineResult:
    """The outcome of :func:`run_pipeline`."""

    report_dir: Path
    index_path: Path
    notebooks: tuple[NotebookRun, ...]
    seconds: float
    findings: tuple[GateFinding, ...] = ()


def find_notebooks(notebooks_dir: str | os.PathLike) -> tuple[Path, ...]:
    """The pipeline's notebooks in ``notebooks_dir``, in numeric-prefix order.

    Raises
    ------
    PipelineError
        If the folder does not exist or holds no ``NN_*.ipynb`` notebook.
    """
    folder = Path(notebooks_dir)
    if not folder.is_dir():
        raise PipelineError(f"notebooks folder {folder} does not exist")
    found = tuple(sorted(folder.glob(NOTEBOOK_GLOB)))
    if not found:
        raise PipelineError(f"notebooks folder {folder} holds no notebook named like {NOTEBOOK_GLOB}")
    return found


@contextlib.contextmanager
def _environment(**values: str) -> Iterator[None]:
    # The kernel inherits os.environ when it starts, which is how the notebooks
    # learn where the data and the report are; restore it afterwards.
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


#: BLAS threads of each kernel, unless the environment already sets them. The pipeline runs two
#: kernels at once (on this project's 2-core machines) and the notebooks' matrix products are small:
#: OpenBLAS's default, a thread per core that spins while it waits for work, only burns the core the
#: other kernel needs (measured on whole runs, the same bytes in every report file: the kernels'
#: CPU time 33 s with two threads each, 30 s with one). The benchmarks run with
#: OPENBLAS_NUM_THREADS=1 for the same reason.
KERNEL_BLAS_THREADS = {"OPENBLAS_NUM_THREADS": "1"}


def _kernel_environment(data_dir, report_dir, rig_file, keep_going: bool) -> dict[str, str]:
    """What a notebook's kernel inherits (see :func:`run_notebook`), as environment variables."""
    return {
        ENV_DATA_DIR: str(Path(data_dir).resolve()),
        ENV_REPORT_DIR: str(Path(report_dir).resolve()),
        ENV_RIG_FILE: "" if rig_file is None else str(Path(rig_file).resolve()),
        ENV_KEEP_GOING: "1" if keep_going else "0",
        ENV_HEADLESS: "1",
        **{name: os.environ.get(name, value) for name, value in KERNEL_BLAS_THREADS.items()},
    }


def _first_line(source: str) -> str:
    for line in source.splitlines():
        if line.strip():
            return line.strip()[:80]
    return "<empty cell>"


#: The kernel's own options: its warning about unencrypted loopback TCP (every Jupyter kernel
#: listens so) would drown the progress lines; the input history stays in memory (the
#: default, a SQLite file in the home folder, is shared by every kernel on the machine).
_KERNEL_ARGUMENTS = ("--IPKernelApp.log_level=ERROR", "--HistoryManager.hist_file=:memory:")

#: Run (silently, outside the history) before each notebook a :class:`SharedKernel` runs: what a
#: notebook can see of the notebook before it goes. Imported modules stay imported, which is the
#: point; the rest is as a fresh kernel has it. Warnings: a new entry in the filters list
#: (then the list put back as it was) clears every module's record of the warnings it showed,
#: so a warning shown once per place in one notebook shows again in the next.
_CLEAN_SLATE = """\
import os, sys, warnings
os.chdir({cwd!r})
if "matplotlib.pyplot" in sys.modules:
    sys.modules["matplotlib.pyplot"].close("all")
_filters = list(warnings.filters)
warnings.simplefilter("default")
warnings.filters[:] = _filters
warnings.onceregistry.clear()
get_ipython().run_line_magic("reset", "-f")
get_ipython().execution_count = 1
"""


class SharedKernel:
    """One Jupyter kernel, and one client of it, that run several notebooks in turn (a context manager).

    Starting a kernel and importing the numerical stack in it (numpy, scipy, pandas,
    matplotlib, python-control, numba's compiled twin) take a few seconds per notebook,
    more than some notebooks' own work: :func:`run_pipeline` runs each lane of notebooks
    in one kernel. Before each notebook the kernel is brought back to what a fresh kernel
    shows a notebook: an empty namespace and input/output history (``%reset -f``),
    execution counts from 1, no open figure, no record of warnings already shown, the
    notebook's folder as working directory. Only imported modules carry over, and the
    package keeps no state between calls but caches of constant content (the schemas,
    the C template, the compiled twin).

    The kernel inherits ``os.environ`` as it is when the context is entered.

    Parameters
    ----------
    cwd : path-like, keyword-only
        The kernel's first working directory.
    startup_timeout_s : float, keyword-only
        How long the kernel may take to start (s).

    Raises
    ------
    PipelineError
        The notebook tooling is not installed.
    """

    def __init__(self, *, cwd: str | os.PathLike, startup_timeout_s: float = 60.0) -> None:
        require_notebook_tooling()
        self.cwd = Path(cwd)
        self.startup_timeout_s = v.positive(startup_timeout_s, "startup_timeout_s")
        self.manager = None
        self.client = None

    def __enter__(self) -> "SharedKernel":
        # nbclient's own kernel manager (what it would start for each notebook), started once
        from jupyter_client import AsyncKernelManager
        from jupyter_core.utils import run_sync

        self.manager = AsyncKernelManager(kernel_name="python3")
        run_sync(self.manager.start_kernel)(extra_arguments=list(_KERNEL_ARGUMENTS), cwd=str(self.cwd))
        # One client for every notebook, where nbclient would make one for each: a new client
        # waits until its new IOPub subscription receives (measured: 0.2 s of the 0.5 s before a
        # notebook's first cell); nbclient uses the client it is given and matches every reply
        # and output to its request by message id, so nothing of the notebook before is read.
        self.client = self.manager.client()
        self.client.start_channels()
        self.client.allow_stdin = False
        try:
            run_sync(self.client.wait_for_ready)(timeout=self.startup_timeout_s)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        # the notebook extra (nbformat, nbclient, nbconvert, jupyter): the core library imports without it
        from jupyter_core.utils import run_sync

        if self.client is not None:
            self.client.stop_channels()
            self.client = None
        if self.manager is not None:
            run_sync(self.manager.shutdown_kernel)(now=True)
            self.manager = None


def run_notebook(
    path: str | os.PathLike,
    *,
    data_dir: str | os.PathLike,
    report_dir: str | os.PathLike,
    timeout_s: float = 600.0,
    parameters: Mapping[str, object] | None = None,
    rig_file: str | os.PathLike | None = None,
    keep_going: bool = False,
    kernel: SharedKernel | None = None,
):
    """Execute one notebook in a fresh kernel and return the executed notebook node.

    Parameters
    ----------
    path : path-like
        The ``.ipynb`` file; it runs with its own folder as working directory.
    data_dir, report_dir : path-like, keyword-only
        Passed to the notebook as :data:`ENV_DATA_DIR` / :data:`ENV_REPORT_DIR`.
    timeout_s : float, keyword-only
        Per-cell time limit (s, > 0).
    parameters : mapping of str to literal, keyword-only
        Values that override the notebook's parameters cell (the first cell
        tagged ``parameters``), as papermill does: a cell of assignments is
        inserted after it, tagged ``injected-parameters``. Every name must be
        one of :func:`notebook_parameters`.
    rig_file : path-like, keyword-only
        Passed as :data:`ENV_RIG_FILE`: the rig JSON of the simulated rig
        (default: the shipped twin).
    kernel : SharedKernel or None, keyword-only
        Run in this kernel, brought back to a clean slate first, instead of a new one; it
        was started with the environment, so `data_dir`, `report_dir`, `rig_file` and
        `keep_going` must be those it was started with.

    Raises
    ------
    PipelineError
        Naming the notebook, the cell (index and first line) and the error;
        or, when `parameters` are given, a notebook without a parameters cell
        or a name it does not define (the message lists the ones it does).
    ParameterError
        `timeout_s` not a positive number.
    """
    # the notebook extra (nbformat, nbclient, nbconvert, jupyter): the core library imports without it
    import nbformat
    from jupyter_core.utils import run_sync
    from nbclient import NotebookClient
    from nbclient.exceptions import CellExecutionError, CellTimeoutError

    timeout_s = v.positive(timeout_s, "timeout_s")
    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    if parameters:
        _inject_parameters(nb, parameters, path)
    failed: dict[str, object] = {}

    def on_cell_error(cell, cell_index, execute_reply):  # nbclient hook
        failed["index"] = cell_index
        failed["source"] = cell.source

    client = NotebookClient(
        nb,
        timeout=timeout_s,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
        on_cell_error=on_cell_error,
        extra_arguments=list(_KERNEL_ARGUMENTS),
        km=None if kernel is None else kernel.manager,
    )
    execute = client.execute
    if kernel is not None:
        client.kc = kernel.client  # nbclient then starts no client of its own (SharedKernel)

        async def clean_slate_then_execute():
            msg_id = client.kc.execute(_CLEAN_SLATE.format(cwd=str(path.parent.resolve())), silent=True,
                                       store_history=False)
            reply = await client.async_wait_for_reply(msg_id)
            if reply is None or reply["content"].get("status") != "ok":
                content = {} if reply is None else reply["content"]
                raise PipelineError(f"notebook {path.name}: the shared kernel could not be reset: "
                                    f"{content.get('ename', 'no reply')}: {content.get('evalue', '')}")
            return await client.async_execute()

        execute = run_sync(clean_slate_then_execute)
    with _environment(**_kernel_environment(data_dir, report_dir, rig_file, keep_going)):
        try:
            execute()
        except (CellExecutionError, CellTimeoutError) as exc:
            where = ""
            if "index" in failed:
                where = f" at cell {failed['index']} ({_first_line(str(failed['source']))!r})"
            ename = getattr(exc, "ename", type(exc).__name__)
            evalue = getattr(exc, "evalue", str(exc).strip().splitlines()[-1] if str(exc).strip() else "")
            hint = ""
            if ename in ("UnsafeDesignError", "DesignError"):  # the design gate, inside the notebook
                hint = ("; no design fit for the target: pneusid run --keep-going finishes the report with "
                        "the design marked unsafe")
            raise PipelineError(f"notebook {path.name} failed{where}: {ename}: {evalue}{hint}") from None
    return nb


def _parameters_cell(nb, path: Path) -> int:
    where = next(
        (i for i, c in enumerate(nb.cells) if "parameters" in c.get("metadata", {}).get("tags", [])), None
    )
    if where is None:
        raise PipelineError(f"notebook {path.name} has no cell tagged 'parameters' to override")
    return where


def notebook_parameters(path: str | os.PathLike) -> dict[str, bool]:
    """The names a notebook's parameters cell assigns, and which of them may be overridden.

    A parameter whose value is read from the environment (``DATA_DIR``,
    ``REPORT_DIR``: ``os.environ.get(...)``) is set by the pipeline itself
    (``--data``, ``--out``) and may not be overridden (False).

    Parameters
    ----------
    path : path-like
        The ``.ipynb`` file.

    Returns
    -------
    dict of str to bool
        Name -> overridable, in the order of the cell.

    Raises
    ------
    PipelineError
        No cell tagged ``parameters``, or one that is not valid Python.

    Examples
    --------
    >>> import nbformat, tempfile, pathlib
    >>> nb = nbformat.v4.new_notebook()
    >>> nb.cells = [nbformat.v4.new_code_cell(
    ...     "import os\\nREPORT_DIR = os.environ.get('PNEUSID_REPORT_DIR', '..')\\nLAM = 0.95",
    ...     metadata={"tags": ["parameters"]})]
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "01_x.ipynb"
    >>> nbformat.write(nb, path)
    >>> notebook_parameters(path)
    {'REPORT_DIR': False, 'LAM': True}
    """
    # the notebook extra (nbformat, nbclient, nbconvert, jupyter): the core library imports without it
    import nbformat

    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    cell = nb.cells[_parameters_cell(nb, path)]
    try:
        tree = ast.parse(cell.source)
    except SyntaxError as exc:
        raise PipelineError(f"notebook {path.name}: its parameters cell is not valid Python ({exc.msg})") from None
    names: dict[str, bool] = {}
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(
            node, ast.AnnAssign) else []
        from_env = "environ" in ast.unparse(node.value) if getattr(node, "value", None) is not None else False
        for target in targets:
            for leaf in ast.walk(target):
                if isinstance(leaf, ast.Name):
                    names[leaf.id] = not from_env
    return names


def _check_overrides(path: Path, parameters: Mapping[str, object]) -> None:
    known = notebook_parameters(path)
    for name in parameters:
        if not str(name).isidentifier():
            raise PipelineError(f"parameter name {name!r} for notebook {path.name} is not a Python identifier")
        if name not in known:
            listed = ", ".join(k for k, ok in known.items() if ok)
            raise PipelineError(
                f"notebook {path.stem} has no parameter {name!r}; its parameters are: {listed}"
            )
        if not known[name]:
            raise PipelineError(
                f"notebook {path.stem}: {name} comes from the environment and is set by the pipeline "
                "(pneusid run --data / --out); it cannot be overridden"
            )


#: Notebook parameters that name a run of the data folder's manifest, with the kind of
#: run each should be: checked before any notebook runs, so a folder of your own logs
#: is answered with the ids it holds and the ``--set`` that names one.
DATA_RUN_PARAMETERS: tuple[tuple[str, str, str], ...] = (
    ("02_identification", "RUN_ID", "identification"),
    ("02_identification", "VALIDATION_ID", "validation"),
)


def _parameter_default(path: Path, name: str) -> object:
    """The literal a notebook's parameters cell assigns to `name` (None when it is not a literal,
    or the notebook has no parameters cell)."""
    import nbformat  # the notebook extra, as for every notebook read here

    nb = nbformat.read(path, as_version=4)
    if not any("parameters" in c.get("metadata", {}).get("tags", []) for c in nb.cells):
        return None  # a notebook without parameters names no run
    tree = ast.parse(nb.cells[_parameters_cell(nb, path)].source)
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == name for t in node.targets):
            try:
                return ast.literal_eval(node.value)
            except ValueError:
                return None
    return None


def check_data_runs(notebooks, data_dir: str | os.PathLike,
                    parameters: Mapping[str, Mapping[str, object]] | None = None) -> None:
    """Refuse a run id (:data:`DATA_RUN_PARAMETERS`) that the data folder's manifest does not hold.

    Parameters
    ----------
    notebooks : sequence of Path
        The notebooks of the run (those absent from it are not checked).
    data_dir : path-like
        The data folder, with its ``manifest.json``.
    parameters : mapping, optional
        The overrides of the run, as :func:`run_pipeline` takes them.

    Raises
    ------
    PipelineError
        An id not in the manifest: the message names the parameter, the ids the
        manifest holds by kind, and the ``--set`` that names one of them.
    ManifestError
        The manifest is missing or malformed.
    """
    from pneusid.logs import read_manifest  # pandas only when run ids are checked: the parent process of pneusid run stays light

    stems = {Path(p).stem: Path(p) for p in notebooks}
    wanted = [(stem, name, kind) for stem, name, kind in DATA_RUN_PARAMETERS if stem in stems]
    named = []
    for stem, name, kind in wanted:
        given = dict((parameters or {}).get(stem, {}))
        value = given[name] if name in given else _parameter_default(stems[stem], name)
        if value is not None:  # a notebook that names no run of the folder needs no manifest
            named.append((stem, name, kind, value))
    if not named:
        return
    entries = read_manifest(data_dir, check_files=False)
    ids = {e.id for e in entries}
    for stem, name, kind, value in named:
        if value in ids:
            continue
        by_kind = {}
        for e in entries:
            by_kind.setdefault(e.kind, []).append(e.id)
        held = "; ".join(f"{k}: {', '.join(repr(i) for i in by_kind[k])}" for k in sorted(by_kind)) or "no runs"
        pick = (by_kind.get(kind) or [e.id for e in entries] or ["RUN"])[0]
        raise PipelineError(
            f"{Path(data_dir) / 'manifest.json'}: no run {value!r} for {stem}.{name} (a run of kind {kind}); "
            f"the manifest holds {held}; name one with --set '{stem}.{name}=\"{pick}\"'"
        )


def _inject_parameters(nb, parameters: Mapping[str, object], path: Path) -> None:
    # the notebook extra (nbformat, nbclient, nbconvert, jupyter): the core library imports without it
    import nbformat

    _check_overrides(path, parameters)
    where = _parameters_cell(nb, path)
    lines = ["# Parameters injected by pneusid.pipeline"]
    for name, value in parameters.items():
        lines.append(f"{name} = {value!r}")
    cell = nbformat.v4.new_code_cell("\n".join(lines), metadata={"tags": ["injected-parameters"]})
    nb.cells.insert(where + 1, cell)


_EMPTY_SCRIPT = re.compile(r'<script src="">\s*</script>')


def _page(body: str, *, banner: str | None) -> str:
    """An exported page made self-contained and linked into the report: no empty
    script tags (the network scripts are switched off), a link back to the index,
    and the red banner when a gate failed."""
    body = _EMPTY_SCRIPT.sub("", body)
    nav = ('<nav class="pneusid-nav" style="font-family:sans-serif;padding:.5em 1em;background:#eef">'
           '<a href="../index.html">&larr; report index</a></nav>')
    if banner:
        nav += ('<div class="pneusid-banner" style="font-family:sans-serif;background:#b00020;color:#fff;'
                f'padding:.6em 1em;font-weight:bold">NOT FIT FOR THE TARGET: {_html.escape(banner)}</div>')
    head, sep, rest = body.partition("<body")
    if not sep:
        return nav + body
    tag_end = rest.index(">") + 1
    return head + sep + rest[:tag_end] + nav + rest[tag_end:]


#: The two HTML exporters (pages without and with the code), built on first use and kept: building
#: one loads and compiles its templates, half the time of an export. An export keeps nothing of
#: the notebook before (nbconvert keys what it keeps by notebook name and overwrites it); the lock
#: keeps two runs in one process from exporting with one exporter at once.
_EXPORTERS: dict[bool, object] = {}
_EXPORT_LOCK = threading.Lock()


def _export_html(nb, target: Path, *, code: bool = True, banner: str | None = None) -> Path:
    # the notebook extra (nbformat, nbclient, nbconvert, jupyter): the core library imports without it
    from nbconvert import HTMLExporter

    # A live widget (the tuner) cannot run in a static page, and its state would make the page
    # load the widget renderer from the network: the page shows the widget's text instead.
    if "widgets" in nb.metadata:
        nb = copy.deepcopy(nb)
        del nb.metadata["widgets"]
    with _EXPORT_LOCK:
        if code not in _EXPORTERS:
            # no script from the network (require.js, MathJax): the report opens offline
            _EXPORTERS[code] = HTMLExporter(template_name="lab", mathjax_url="", require_js_url="",
                                            exclude_input=not code, exclude_input_prompt=not code,
                                            exclude_output_prompt=not code)
        body, _ = _EXPORTERS[code].from_notebook_node(nb)
    return atomic_write_text(target, _page(body, banner=banner))


def _warm_up() -> None:
    """Import what the gates, the export and the index use (:func:`run_pipeline`): the index is
    written after the last notebook, and its first call would import them there (0.4 s)."""
    import nbconvert  # noqa: F401

    import pneusid.gains  # noqa: F401
    import pneusid.ident.modelfile  # noqa: F401
    import pneusid.ident.search  # noqa: F401
    import pneusid.loadcases  # noqa: F401
    import pneusid.report  # noqa: F401


def _written_since(path: Path, start_epoch: float) -> bool:
    return path.is_file() and path.stat().st_mtime >= start_epoch - 1e-3


def _model_finding(report: Path, stage: str, start_epoch: float) -> GateFinding | None:
    path = report / MODEL_FILE
    if not _written_since(path, start_epoch):
        return None
    status, reasons = model_verdict(path)
    return GateFinding(stage, "model", tuple(reasons)) if status == "reject" else None


def _design_finding(report: Path, stage: str, start_epoch: float) -> GateFinding | None:
    path = report / GAINS_FILE
    if not _written_since(path, start_epoch):
        return None
    # python-control, scipy: loaded by the check that reads the file (the pipeline imports only numpy)
    from pneusid.gains import read_gains

    g = read_gains(path)
    return None if g.safe else GateFinding(stage, "design", tuple(g.verdict.reasons))


def _remove_stale_target_files(report: Path, start_epoch: float, say) -> None:
    """After a stop, the gains and C header of an earlier run must not sit beside a
    report that says this run's model or design is unfit: they are removed."""
    for name in (GAINS_FILE, HEADER_FILE):
        path = report / name
        if path.is_file() and not _written_since(path, start_epoch):
            path.unlink()
            say(f"removed {path} (from an earlier run; this run stopped before writing it)")


#: What executing and exporting the notebooks needs, installed by the ``notebook`` extra
#: (``pip install 'pneusid[notebook]'``); the core library imports without any of it.
NOTEBOOK_TOOLING = ("nbformat", "nbclient", "nbconvert", "ipykernel")


def require_notebook_tooling() -> None:
    """Check that the notebook tooling is installed, before any notebook runs.

    Raises
    ------
    PipelineError
        Naming the first module of :data:`NOTEBOOK_TOOLING` that cannot be imported and
        the extra that installs it.
    """
    for name in NOTEBOOK_TOOLING:
        try:
            importlib.import_module(name)
        except ImportError as exc:
            raise PipelineError(
                f"executing the notebooks needs the notebook tooling, which is not installed (cannot import "
                f"{name}: {exc}); install the notebook extra: pip install 'pneusid[notebook]'"
            ) from None


def run_pipeline(
    *,
    notebooks_dir: str | os.PathLike | None = None,
    data_dir: str | os.PathLike | None = None,
    report_dir: str | os.PathLike = "reports",
    timeout_s: float = 600.0,
    progress: Callable[[str], None] | None = None,
    parameters: Mapping[str, Mapping[str, object]] | None = None,
    rig_file: str | os.PathLike | None = None,
    keep_going: bool = False,
    jobs: int = 2,
) -> PipelineResult:
    """Execute every notebook in order, export each as HTML, write ``index.html``.

    Parameters
    ----------
    notebooks_dir, data_dir, report_dir : path-like, keyword-only
        Where the notebooks are, where the raw logs are (read only), and where the
        report goes (created if needed; not inside a data folder, and neither
        folder inside the other). None: the repository's ``notebooks/`` and
        shipped logs, located from the package (:func:`default_notebooks_dir`,
        :func:`default_data_dir`), so the pipeline runs from any folder.
    timeout_s : float, keyword-only
        Per-cell time limit (s, > 0).
    progress : callable or None, keyword-only
        Receives one line per notebook (start and finish with timing); None (default): silent
        (`pneusid run` prints them).
    parameters : mapping, keyword-only
        Per-notebook parameter overrides, keyed by notebook stem (e.g.
        ``{"03_pfc_o_tuning": {"CHOSEN_LAM": 0.9}}``); see :func:`run_notebook`.
    rig_file : path-like, keyword-only
        The rig JSON the load cases run on (``pneusid rig calibrate``); default
        the shipped twin calibrated to the paper's tables. Read (and checked)
        here first, so a bad file stops the run before any notebook.
    keep_going : bool, keyword-only
        Finish on a rejected model or an unsafe design (module docstring),
        every page bannered; default: stop at the stage.
    jobs : int, keyword-only
        1 runs every notebook in turn, in one kernel; 2 (default) runs the
        :data:`SIDE_NOTEBOOKS` in a second kernel beside the others.

    Returns
    -------
    PipelineResult

    Raises
    ------
    PipelineError
        The notebook tooling is not installed (:func:`require_notebook_tooling`);
        a gate failed (``pipeline stopped at <stage>: ...``, with the reasons;
        the partial report is written first); or a notebook fails: which notebook, which cell, the error; before
        anything runs, a missing folder, the report folder inside the data
        folder or the reverse, an override of an unknown notebook or
        parameter, or a run id the data folder does not hold (:func:`check_data_runs`).
    OutputPathError
        The report folder lies inside a data folder.
    """
    lock = threading.Lock()
    _say = progress or (lambda line: None)

    def say(line: str) -> None:  # one line at a time, from either kernel's thread
        with lock:
            _say(line)

    timeout_s = v.positive(timeout_s, "timeout_s")
    keep_going = v.flag(keep_going, "keep_going")
    jobs = v.integer(jobs, "jobs", minimum=1, maximum=2)
    require_notebook_tooling()
    notebooks = find_notebooks(default_notebooks_dir() if notebooks_dir is None else notebooks_dir)
    data = default_data_dir() if data_dir is None else Path(data_dir)
    if not data.is_dir():
        raise PipelineError(f"data folder {data} does not exist (expected raw logs and manifest.json)")
    check_output_folder(report_dir, name="report folder")
    data_r, report_r = data.resolve(), Path(report_dir).resolve()
    if data_r == report_r or data_r.is_relative_to(report_r) or report_r.is_relative_to(data_r):
        raise PipelineError(
            f"the report folder {report_dir} and the data folder {data} overlap; the pipeline reads the "
            "data folder and rebuilds parts of the report folder, so keep them apart"
        )
    overrides = dict(parameters or {})
    unknown = set(overrides) - {p.stem for p in notebooks}
    if unknown:
        raise PipelineError(
            f"parameters given for unknown notebooks {sorted(unknown)}; the notebooks are "
            f"{[p.stem for p in notebooks]}"
        )
    for path in notebooks:  # every override checked before the first notebook runs
        if overrides.get(path.stem):
            _check_overrides(path, overrides[path.stem])
    check_data_runs(notebooks, data, overrides)
    if rig_file is not None:
        # python-control, scipy: loaded by the check that reads the file (the pipeline imports only numpy)
        from pneusid.rig import read_rig

        read_rig(rig_file)
    report = Path(report_dir)
    report.mkdir(parents=True, exist_ok=True)
    findings: list[GateFinding] = []
    start = time.perf_counter()
    start_epoch = time.time()
    stopped = None
    done: dict[Path, tuple[object, float]] = {}
    total_n = len(notebooks)
    numbers = {path: i for i, path in enumerate(notebooks, 1)}

    def execute(path: Path, kernel: SharedKernel):
        i = numbers[path]
        say(f"[{i}/{total_n}] {path.name} …")
        t0 = time.perf_counter()
        nb = run_notebook(path, data_dir=data, report_dir=report, timeout_s=timeout_s,
                          parameters=overrides.get(path.stem), rig_file=rig_file, keep_going=keep_going,
                          kernel=kernel)
        seconds = time.perf_counter() - t0
        say(f"[{i}/{total_n}] {path.name} done in {seconds:.1f} s")
        return nb, seconds

    # The notebooks that write no gated file and read nothing of the chain but what one
    # named chain notebook wrote (SIDE_NOTEBOOKS) run beside the others when jobs > 1; the
    # rest run in order, each gate checked right after the notebook that wrote the file.
    side = [p for p in notebooks if p.stem in SIDE_NOTEBOOKS] if jobs > 1 else []
    chain = [p for p in notebooks if p not in side]
    env = _kernel_environment(data, report, rig_file, keep_going)
    def export(path: Path, nb, banner):
        html = _export_html(nb, report / "notebooks" / f"{path.stem}.html", code=False, banner=banner)
        code_html = _export_html(nb, report / "notebooks" / f"{path.stem}.code.html", code=True, banner=banner)
        return html, code_html

    # Each page is exported as soon as its notebook has run, beside the next notebook
    # (exporter thread); a gate finding later re-exports every page with the banner.
    exports: dict[Path, object] = {}
    stop_side = threading.Event()
    notebooks_dir_r = notebooks[0].parent

    # set when a chain notebook has run and its gates let the run go on (or when it stops)
    passed = {path.stem: threading.Event() for path in chain}

    def run_side() -> dict[Path, tuple[object, float]]:  # the side lane, in its own kernel
        out: dict[Path, tuple[object, float]] = {}
        with SharedKernel(cwd=notebooks_dir_r) as kernel:
            for path in side:
                after = SIDE_NOTEBOOKS.get(path.stem)
                if after in passed:
                    passed[after].wait()
                if stop_side.is_set():  # not needed once the run stopped or failed
                    break
                out[path] = execute(path, kernel)
                exports[path] = exporter.submit(export, path, out[path][0], None)
        return out

    with _environment(**env), ThreadPoolExecutor(max_workers=1) as pool, \
            ThreadPoolExecutor(max_workers=1) as exporter:
        # The gates read the model and gains files with the package (numpy, python-control)
        # and the pages are exported with nbconvert: imported here first, in the exporter's
        # thread while the first notebooks run, not on the way from one notebook to the next.
        exporter.submit(_warm_up)
        side_future = pool.submit(run_side) if side else None
        try:
            with SharedKernel(cwd=notebooks_dir_r) as kernel:
                for path in chain:
                    try:
                        done[path] = execute(path, kernel)
                    except PipelineError:
                        _remove_stale_target_files(report, start_epoch, say)  # a failed run exports nothing old
                        raise
                    exports[path] = exporter.submit(export, path, done[path][0], None)
                    for check in (_model_finding, _design_finding):
                        found = check(report, path.stem, start_epoch)
                        if found is not None and all(f.what != found.what for f in findings):
                            findings.append(found)
                            say(("KEEP GOING past " if keep_going else "STOP at ") + found.sentence())
                    if findings and not keep_going:
                        stopped = findings[0]
                        break
                    passed[path.stem].set()
        finally:
            if stopped is not None or len(done) < len(chain):
                stop_side.set()
                for event in passed.values():
                    event.set()  # a waiting side notebook learns that the run stopped
        if side_future is not None:
            done.update(side_future.result())  # a side notebook's failure is raised here
        pages = {path: future.result() for path, future in exports.items()}
    executed = [(path, *done[path]) for path in notebooks if path in done]
    if stopped is not None:
        _remove_stale_target_files(report, start_epoch, say)
    banner = " | ".join(f.sentence() for f in findings) or None
    runs = []
    for path, nb, seconds in executed:
        html, code_html = export(path, nb, banner) if banner else pages[path]  # every page bannered
        runs.append(NotebookRun(name=path.stem, seconds=seconds, html_path=html, code_html_path=code_html))
    index = write_index(report, notebooks=tuple(runs), findings=tuple(findings), data_dir=data,
                        stopped_at=None if stopped is None else stopped.stage, since_epoch=start_epoch)
    total = time.perf_counter() - start
    if stopped is not None:
        raise PipelineError(
            f"pipeline stopped at {stopped.stage}: {stopped.sentence().split(': ', 1)[1]} "
            f"(the partial report is {index}; --keep-going finishes it bannered 'not fit for the target')"
        )
    say(f"report written: {index.resolve()} ({total:.1f} s)")
    return PipelineResult(report_dir=report, index_path=index, notebooks=tuple(runs), seconds=total,
                          findings=tuple(findings))
