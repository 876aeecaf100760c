"""``pneusid app``: a started server answers the printed URL and refuses a request without its token."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("voila", reason="pneusid app needs voila (the notebook extra)")


class _NoRedirect(urllib.request.HTTPRedirectHandler):
    def redirect_request(self, *args, **kwargs):  # see the refusal itself, not the login page
        return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def as_in_a_terminal() -> None:
    """For Popen's preexec_fn: Ctrl-C's signal at its default disposition, as in a terminal.

    A job a non-interactive shell starts in the background (``.ci/run &``, ``nohup``) has
    SIGINT ignored, and its children inherit that, so a server started from such a test
    run would never see the Ctrl-C the test sends; a person's terminal does not do that.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_app(tmp_path: Path, *args: str):
    """Start ``pneusid app`` on a free loopback port; return (process, printed URL) once it answers."""
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    proc = subprocess.Popen([sys.executable, "-m", "pneusid", "app", "--port", str(port), "--output-dir",
                             str(tmp_path), *args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env=env, start_new_session=True, preexec_fn=as_in_a_terminal)
    line = proc.stdout.readline()
    match = re.search(r"(http://127\.0\.0\.1:\d+/\?token=\S+)", line)
    assert match, f"no URL printed: {line!r}"
    url = match.group(1)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=5):
                return proc, url
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            time.sleep(0.5)
    stop(proc)
    pytest.fail(f"pneusid app did not answer {url} within 60 s")


def stop(proc) -> bool:
    """Ctrl-C the server (its process group, by the pid we started); True when it stopped on it."""
    os.killpg(proc.pid, signal.SIGINT)  # as Ctrl-C in its terminal
    try:
        proc.wait(timeout=30)
        return True
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return False


def test_app_serves_with_token_and_refuses_without(tmp_path):
    proc, url = start_app(tmp_path)
    try:
        with urllib.request.urlopen(url, timeout=30) as resp:
            assert resp.status == 200
        bare = url.split("?")[0]
        opener = urllib.request.build_opener(_NoRedirect)
        for refused in (bare, bare + "?token=wrong"):
            with pytest.raises(urllib.error.HTTPError) as err:  # sent to the login page, not served
                opener.open(refused, timeout=30)
            assert err.value.code in (401, 403) or (err.value.code == 302
                                                    and "/login" in err.value.headers["Location"])
    finally:
        stopped = stop(proc)
    assert stopped and proc.returncode == 0 and "stopped" in proc.stdout.read()


def test_app_bad_model_is_one_line(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pneusid", "app", "--model", str(tmp_path / "none.json")],
                       capture_output=True, text=True, timeout=60,
                       env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")})
    assert r.returncode == 2 and "--model" in r.stderr and "no such file" in r.stderr
