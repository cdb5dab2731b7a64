"""Reading recordings back: the check that a file is a whole recording, the Rerun viewer, and the headless
viewer that renders a screenshot.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ...errors import UserError
from .blueprint import TIMELINE


class GraphicsUnavailable(UserError):
    """The headless Rerun viewer found no graphics adapter (no GPU, no software Vulkan)."""


def rerun_executable() -> str:
    """The ``rerun`` executable that rerun-sdk installs (next to this Python first)."""
    sibling = Path(sys.executable).parent / "rerun"
    if sibling.is_file() and os.access(sibling, os.X_OK):
        return str(sibling)
    found = shutil.which("rerun")
    if found is None:
        raise UserError("rerun: viewer executable not found (it comes with rerun-sdk)")
    return found


_VULKAN_HINT = ("the viewer needs a GPU or software Vulkan; on Debian/Ubuntu: "
                "sudo apt-get install mesa-vulkan-drivers")


def display_problem() -> str | None:
    """Why a viewer window cannot open here (Linux without DISPLAY/WAYLAND_DISPLAY), or None."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def check_recording(path: str | Path) -> None:
    """Raise a one-line :class:`UserError` unless ``path`` is a whole Rerun recording with a ``sim_time`` timeline.

    Reads the file's header and footer (a stub, a truncated file left by a ``kill -9``
    or any other file fails in milliseconds), not its data.
    """
    p = Path(path)
    if not p.is_file():
        raise UserError(f"{p}: recording not found")
    if p.suffix != ".rrd":
        raise UserError(f"{p}: not a Rerun recording (.rrd)")
    if not any(TIMELINE in t for t in timelines(p)):
        raise UserError(f"{p}: recording holds no {TIMELINE} data (an empty or interrupted recording)")


def timelines(p: Path) -> set[str]:
    """The timelines of the whole recording at ``p``; a one-line :class:`UserError` if it is not one."""
    from rerun.chunk import RrdReader

    try:
        with open(p, "rb") as f:
            head = f.read(4)
    except OSError as exc:
        raise UserError(f"{p}: cannot read: {exc.strerror}") from None
    if head[:3] != b"RRF":
        raise UserError(f"{p}: not a Rerun recording (no RRF header)")
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer": reported below as incomplete
            store = RrdReader(p).store()
        return {str(c) for c in store.schema().index_columns()}
    except Exception as exc:  # noqa: BLE001 - rerun raises RuntimeError/ValueError with a long text
        reason = " ".join(str(exc).split()).replace(f"Failed to read RRD file at {p}: ", "")
        raise UserError(f"{p}: incomplete or corrupt recording ({reason[:160]})") from None


def _viewer_env() -> dict[str, str]:
    """The viewer's environment: without the CLI's RUST_LOG=off (the viewer's log is how we see it start)."""
    env = dict(os.environ)
    if env.get("RUST_LOG") == "off":
        del env["RUST_LOG"]
    return env


def view(path: str | Path) -> subprocess.Popen[bytes]:
    """Open a recording in the Rerun viewer, as a detached subprocess; return it."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: no such recording")
    return subprocess.Popen([rerun_executable(), str(path)], start_new_session=True, env=_viewer_env())


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class HeadlessViewer:
    """A headless Rerun viewer subprocess of a given window size, with a ViewerClient.

    Raises :class:`GraphicsUnavailable` when the viewer finds no graphics adapter.
    """

    def __init__(self, width: int = 1600, height: int = 900, *, welcome_screen: bool = True,
                 timeout: float = 30.0) -> None:
        from rerun.experimental import ViewerClient

        self.port = _free_port()
        self.url = f"rerun+http://127.0.0.1:{self.port}/proxy"
        self._log = tempfile.TemporaryFile()
        cmd = [rerun_executable(), "--headless", "--window-size", f"{int(width)}x{int(height)}",
               "--port", str(self.port)]
        if not welcome_screen:
            cmd.append("--hide-welcome-screen")
        env = dict(_viewer_env(), RERUN_APP_ONLY="true")
        self.process = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                        start_new_session=True)
        # Ready once it answers and has painted its first frame ("Headless viewer running at
        # WxH" in its log; 5 s of answering without that line also counts). A viewer without
        # a graphics adapter answers briefly, then panics on its first frame.
        deadline = time.monotonic() + timeout
        answered: float | None = None
        while True:
            if self.process.poll() is not None:
                text = self.output()
                self.close()
                if any(w in text.lower() for w in _NO_GRAPHICS):
                    raise GraphicsUnavailable(f"headless viewer: no graphics adapter; {_VULKAN_HINT}")
                raise UserError(f"headless viewer exited with {self.process.returncode}: {_panic_line(text)}")
            if answered is None:
                try:
                    self.client = ViewerClient(self.url)
                    self.client.get_state()
                    answered = time.monotonic()
                except Exception:  # noqa: BLE001 - not up yet
                    pass
            if answered is not None and ("Headless viewer running" in self.output()
                                         or time.monotonic() - answered > 5.0):
                break
            if time.monotonic() > deadline:
                self.close()
                raise UserError(f"headless viewer not ready within {timeout:g} s")
            time.sleep(0.1)

    def output(self) -> str:
        """Everything the viewer printed so far."""
        self._log.seek(0)
        return self._log.read().decode(errors="replace")

    def close(self) -> None:
        """Terminate the viewer (its process group) and wait for it."""
        if self.process.poll() is None:
            try:
                os.killpg(self.process.pid, signal.SIGTERM)
                self.process.wait(timeout=10)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.process.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                self.process.wait(timeout=10)
        self._log.close()

    def __enter__(self) -> HeadlessViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_NO_GRAPHICS = ("no graphics adapter", "failed to get render context")


def _panic_line(text: str) -> str:
    """The viewer's panic message, else its last line of output."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if "panicked" in ln:
            return ln[-300:]
    return lines[-1][-300:] if lines else "no output"


def screenshot(
    rrd_path: str | Path, png_path: str | Path, width: int = 1600, height: int = 900, *, timeout: float = 60.0
) -> list[str]:
    """Open a recording in a headless viewer, wait until it is loaded, save a PNG.

    The time cursor is put at the end of ``sim_time``. Returns the names of the views
    the viewer shows (the blueprint's). Raises :class:`GraphicsUnavailable` where no
    graphics adapter exists (on a machine without a GPU, Mesa's software Vulkan —
    Debian ``mesa-vulkan-drivers`` — is enough).
    """
    rrd = Path(rrd_path).resolve()
    png = Path(png_path).resolve()
    check_recording(rrd)
    if not png.parent.is_dir():
        raise UserError(f"{png_path}: directory {png.parent} does not exist")
    with HeadlessViewer(width, height, welcome_screen=False, timeout=timeout) as viewer:
        client = viewer.client
        client.open(str(rrd))
        deadline = time.monotonic() + timeout
        while True:
            state = client.get_state()
            loaded = not state.loading and any(r.timelines for r in state.recordings)
            if loaded and state.views:
                break
            if time.monotonic() > deadline:
                raise UserError(f"{rrd}: not loaded in the viewer within {timeout:g} s")
            time.sleep(0.1)
        for rec in state.recordings:
            for tl in rec.timelines:
                if tl.name == TIMELINE and tl.end is not None:
                    client.set_time(TIMELINE, duration=np.timedelta64(int(tl.end), "ns"), play_state="paused")
        client.save_screenshot(str(png))  # paints first (blocks until saved)
        time.sleep(0.5)
        client.save_screenshot(str(png))  # again, once the views have laid out and fetched
        return [v.name for v in client.get_state().views]
