"""Run the ordered notebooks headless and assemble the report (``make run``).

The notebooks are the pipeline: ``01_excitation`` … ``05_paper_reproduction``, run
in the order of their numeric prefix. Each reads its inputs (the raw-log folder and
the report folder) from the environment variables :data:`ENV_DATA_DIR` and
:data:`ENV_REPORT_DIR` in its first cell, so the same notebook runs in JupyterLab
(defaults: the shipped logs, ``reports/``), under nbval, and here.

Every file is written atomically (``pneusid._files``): an interrupted run leaves
the previous report files whole, never a half-written one. The report folder
may not lie inside a data folder (:func:`pneusid._files.check_output_folder`),
and every parameter override is checked against the notebook's parameters cell
before the first notebook runs.
"""

from __future__ import annotations

import ast
import contextlib
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Mapping

from pneusid import _validate as v
from pneusid._files import atomic_write_text, check_output_folder
from pneusid.errors import PipelineError

__all__ = [
    "ENV_DATA_DIR",
    "ENV_REPORT_DIR",
    "ENV_RIG_FILE",
    "NOTEBOOK_GLOB",
    "NotebookRun",
    "PipelineResult",
    "find_notebooks",
    "notebook_parameters",
    "run_notebook",
    "run_pipeline",
]

ENV_DATA_DIR = "PNEUSID_DATA_DIR"
ENV_REPORT_DIR = "PNEUSID_REPORT_DIR"
#: The rig JSON the load cases run on (empty: the shipped twin, pneusid.rig.PAPER_TWIN_FILE).
ENV_RIG_FILE = "PNEUSID_RIG_FILE"
NOTEBOOK_GLOB = "[0-9][0-9]_*.ipynb"


@dataclass(frozen=True)
class NotebookRun:
    """One executed notebook: its name, wall time and the HTML written for it."""

    name: str
    seconds: float
    html_path: Path


@dataclass(frozen=True)
class PipelineResult:
    """The outcome of :func:`run_pipeline`."""

    report_dir: Path
    index_path: Path
    notebooks: tuple[NotebookRun, ...]
    seconds: float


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


def _first_line(source: str) -> str:
    for line in source.splitlines():
        if line.strip():
            return line.strip()[:80]
    return "<empty cell>"


def run_notebook(
    path: str | os.PathLike,
    *,
    data_dir: str | os.PathLike,
    report_dir: str | os.PathLike,
    timeout_s: float = 600.0,
    parameters: Mapping[str, object] | None = None,
    rig_file: str | os.PathLike | None = None,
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

    Raises
    ------
    PipelineError
        Naming the notebook, the cell (index and first line) and the error;
        or, when `parameters` are given, a notebook without a parameters cell
        or a name it does not define (the message lists the ones it does).
    ParameterError
        `timeout_s` not a positive number.
    """
    import nbformat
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
        # The kernel listens on loopback TCP as every Jupyter kernel does; its
        # per-start warning about unencrypted TCP would drown the progress lines.
        extra_arguments=["--IPKernelApp.log_level=ERROR"],
    )
    env = {
        ENV_DATA_DIR: str(Path(data_dir).resolve()),
        ENV_REPORT_DIR: str(Path(report_dir).resolve()),
        ENV_RIG_FILE: "" if rig_file is None else str(Path(rig_file).resolve()),
    }
    with _environment(**env):
        try:
            client.execute()
        except (CellExecutionError, CellTimeoutError) as exc:
            where = ""
            if "index" in failed:
                where = f" at cell {failed['index']} ({_first_line(str(failed['source']))!r})"
            ename = getattr(exc, "ename", type(exc).__name__)
            evalue = getattr(exc, "evalue", str(exc).strip().splitlines()[-1] if str(exc).strip() else "")
            raise PipelineError(f"notebook {path.name} failed{where}: {ename}: {evalue}") from None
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


def _inject_parameters(nb, parameters: Mapping[str, object], path: Path) -> None:
    import nbformat

    _check_overrides(path, parameters)
    where = _parameters_cell(nb, path)
    lines = ["# Parameters injected by pneusid.pipeline"]
    for name, value in parameters.items():
        lines.append(f"{name} = {value!r}")
    cell = nbformat.v4.new_code_cell("\n".join(lines), metadata={"tags": ["injected-parameters"]})
    nb.cells.insert(where + 1, cell)


def _export_html(nb, target: Path) -> Path:
    from nbconvert import HTMLExporter

    body, _ = HTMLExporter(template_name="lab").from_notebook_node(nb)
    return atomic_write_text(target, body)


def run_pipeline(
    *,
    notebooks_dir: str | os.PathLike = "notebooks",
    data_dir: str | os.PathLike = "data/experiments",
    report_dir: str | os.PathLike = "reports",
    timeout_s: float = 600.0,
    progress: Callable[[str], None] | None = print,
    parameters: Mapping[str, Mapping[str, object]] | None = None,
    rig_file: str | os.PathLike | None = None,
) -> PipelineResult:
    """Execute every notebook in order, export each as HTML, write ``index.html``.

    Parameters
    ----------
    notebooks_dir, data_dir, report_dir : path-like, keyword-only
        Where the notebooks are, where the raw logs are (read only), and where the
        report goes (created if needed; not inside a data folder, and neither
        folder inside the other).
    timeout_s : float, keyword-only
        Per-cell time limit (s, > 0).
    progress : callable or None, keyword-only
        Receives one line per notebook (start and finish with timing).
    parameters : mapping, keyword-only
        Per-notebook parameter overrides, keyed by notebook stem (e.g.
        ``{"03_pfc_o_tuning": {"CHOSEN_LAM": 0.9}}``); see :func:`run_notebook`.
    rig_file : path-like, keyword-only
        The rig JSON the load cases run on (``pneusid rig calibrate``); default
        the shipped twin calibrated to the paper's tables. Read (and checked)
        here first, so a bad file stops the run before any notebook.

    Returns
    -------
    PipelineResult

    Raises
    ------
    PipelineError
        If a notebook fails: which notebook, which cell, the error; before
        anything runs, a missing folder, the report folder inside the data
        folder or the reverse, or an override of an unknown notebook or
        parameter.
    OutputPathError
        The report folder lies inside a data folder.
    """
    from pneusid.report import write_index

    say = progress or (lambda line: None)
    timeout_s = v.positive(timeout_s, "timeout_s")
    notebooks = find_notebooks(notebooks_dir)
    data = Path(data_dir)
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
    if rig_file is not None:
        from pneusid.rig import read_rig

        read_rig(rig_file)
    report = Path(report_dir)
    report.mkdir(parents=True, exist_ok=True)
    runs: list[NotebookRun] = []
    start = time.perf_counter()
    for i, path in enumerate(notebooks, 1):
        say(f"[{i}/{len(notebooks)}] {path.name} …")
        t0 = time.perf_counter()
        nb = run_notebook(path, data_dir=data, report_dir=report, timeout_s=timeout_s,
                          parameters=overrides.get(path.stem), rig_file=rig_file)
        html = _export_html(nb, report / "notebooks" / f"{path.stem}.html")
        seconds = time.perf_counter() - t0
        runs.append(NotebookRun(name=path.stem, seconds=seconds, html_path=html))
        say(f"[{i}/{len(notebooks)}] {path.name} done in {seconds:.1f} s")
    index = write_index(report, notebooks=tuple(runs))
    total = time.perf_counter() - start
    say(f"report written: {index.resolve()} ({total:.1f} s)")
    return PipelineResult(report_dir=report, index_path=index, notebooks=tuple(runs), seconds=total)
