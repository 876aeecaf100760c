"""``pneusid app``: the PFC-O tuner as a standalone web page (Voilà serving a small notebook)."""

from __future__ import annotations

import argparse

__all__ = ["HELP", "register"]

HELP = "serve the interactive PFC-O tuner as a web page (Voila), with token authentication"

_LOOPBACK = ("127.0.0.1", "localhost", "::1")


def register(subparsers) -> None:
    """Add the ``app`` subcommand to `subparsers` (argparse sub-parsers action)."""
    p = subparsers.add_parser(
        "app",
        help=HELP,
        description=(
            "Serve the tuner (λ, n1, observer poles, offset-free options, load case, step; the step on the "
            "twin and on the linear model, the design gate's verdict, the margins, the λ/n1 map; write "
            "gains.json through the gate of pneusid design, and the C header) as a page for a browser, "
            "through Voilà. It listens on 127.0.0.1 only unless --host says otherwise, with a fresh token: "
            "the printed URL carries it and a request without it is refused. Ctrl-C stops it."
        ),
    )
    p.add_argument("--model", default=None, metavar="MODEL.json",
                   help="model JSON (pneusid identify); default the paper's eq. (1)")
    p.add_argument("--rig", default=None, metavar="RIG.json",
                   help="rig file of the twin (pneusid rig calibrate); default the shipped twin")
    p.add_argument("--port", type=int, default=8866, help="TCP port, 1..65535 (default %(default)s)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only); any other address "
                        "exposes the tuner, and writing files in the output folder, to whoever can reach "
                        "it and holds the token")
    p.add_argument("--output-dir", default=".", metavar="DIR",
                   help="folder the page writes gains.json and the C header into (default: here)")
    p.set_defaults(func=_app)


def _app(args: argparse.Namespace) -> int:
    import os
    import secrets
    import subprocess
    import sys
    from pathlib import Path

    from pneusid import _validate as v
    from pneusid.tunerpanel import APP_ENV, APP_NOTEBOOK

    port = v.integer(args.port, "--port", minimum=1, maximum=65535)
    for option, path in (("--model", args.model), ("--rig", args.rig)):
        if path is not None and not Path(path).is_file():
            raise FileNotFoundError(f"{option} {path}: no such file")
    if args.model is not None:
        from pneusid.cli import _common as common

        common.read_model_option(args.model)  # a bad model file fails here, in one line, not in the page
    try:
        import voila  # noqa: F401  (the notebook extra)
    except ModuleNotFoundError:
        from pneusid.errors import PneusidError

        raise PneusidError("pneusid app needs voila and ipywidgets: pip install 'pneusid[notebook]'") from None
    token = secrets.token_urlsafe(24)
    env = {**os.environ, APP_ENV["model"]: str(Path(args.model).resolve()) if args.model else "",
           APP_ENV["rig"]: str(Path(args.rig).resolve()) if args.rig else "",
           APP_ENV["output_dir"]: str(Path(args.output_dir).resolve())}
    cmd = [sys.executable, "-m", "voila", str(APP_NOTEBOOK), "--no-browser", f"--port={port}",
           f"--Voila.ip={args.host}", f"--Voila.token={token}", "--Voila.port_retries=0"]
    host = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{host}:{port}/?token={token}"
    if args.host not in _LOOPBACK:
        print(f"WARNING: listening on {args.host}: anyone who can reach this address and port and has the URL "
              "can tune and write files in the output folder; the traffic is not encrypted", flush=True)
    print(f"PFC-O tuner at {url}  (Ctrl-C to stop)", flush=True)
    proc = subprocess.Popen(cmd, env=env)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
        print("stopped", flush=True)
        return 0
