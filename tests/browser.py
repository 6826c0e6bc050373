"""Headless Chromium for the tests that open pages robo writes (robo view's, the docs site, DVC's plots)."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest

# every network request goes to a closed port: only file:// loads
OFFLINE = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--proxy-server=127.0.0.1:9", "--proxy-bypass-list=<-loopback>", "--allow-file-access-from-files"]


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    if found is None:
        pytest.fail("chromium not found: scripts/setup.sh dev installs it (Debian: apt-get install chromium)")
    return found


class DevTools:
    """Chromium's DevTools protocol over --remote-debugging-pipe (fds 3 and 4, NUL-framed JSON)."""

    def __init__(self, chromium: str, flags: list[str]) -> None:
        import os

        to_browser, self._write = os.pipe()
        self._read, from_browser = os.pipe()

        def fds() -> None:  # in the child, before exec: the protocol's two fds
            os.dup2(to_browser, 3)
            os.dup2(from_browser, 4)

        self.proc = subprocess.Popen([chromium, *flags, "--remote-debugging-pipe", "about:blank"], pass_fds=(3, 4),
                                     preexec_fn=fds, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        os.close(to_browser)
        os.close(from_browser)
        self.ids, self.buffer, self.session = 0, b"", None
        self.events: list[dict] = []  # what came in between replies (console messages, log entries, ...)

    def send(self, method: str, **params):
        import os

        self.ids += 1
        message = {"id": self.ids, "method": method, "params": params}
        if self.session:
            message["sessionId"] = self.session
        os.write(self._write, json.dumps(message).encode() + b"\0")
        while True:  # events come in between: kept in self.events
            while b"\0" not in self.buffer:
                chunk = os.read(self._read, 1 << 16)
                assert chunk, f"chromium exited: {self.proc.stderr.read().decode()[-2000:]}"
                self.buffer += chunk
            raw, self.buffer = self.buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self.ids:
                assert "error" not in reply, reply
                return reply["result"]
            if "method" in reply:
                self.events.append(reply)

    def close(self) -> None:
        import os

        try:
            self.session = None
            self.send("Browser.close")
            self.proc.wait(20)
        finally:
            if self.proc.poll() is None:  # it did not close: never leave a browser behind
                self.proc.kill()
                self.proc.wait()
            os.close(self._write)
            os.close(self._read)
