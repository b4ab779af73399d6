"""Long commands show a progress bar on a terminal and none when piped (issue #15)."""

from __future__ import annotations

import fcntl
import os
import struct
import subprocess
import sys
import termios

import pytest


def on_a_terminal(command: list[str]) -> tuple[int, str]:
    """Exit status and everything printed when ``command`` runs on a 24 x 100 terminal."""
    master, slave = os.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    process = subprocess.Popen(command, stdin=slave, stdout=slave, stderr=slave,
                               close_fds=True)
    os.close(slave)
    output = bytearray()
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the terminal closed
            break
        if not data:
            break
        output.extend(data)
    os.close(master)
    return process.wait(), output.decode(errors="replace")


@pytest.mark.parametrize("arguments, label", [
    (["candidates", "--count", "300", "--floor", "0"], "candidates"),
    (["candidates", "--count", "30", "--path"], "candidates"),
])
def test_candidates_show_progress_on_a_terminal_only(arguments, label, tmp_path):
    command = [sys.executable, "-m", "calibkit", *arguments]
    piped = subprocess.run([*command, "--out", str(tmp_path / "piped.csv")],
                           capture_output=True, text=True)
    assert piped.returncode == 0 and "%|" not in piped.stderr and label + ":" not in piped.stderr
    status, text = on_a_terminal([*command, "--out", str(tmp_path / "tty.csv")])
    assert status == 0 and f"{label}:" in text and "%|" in text
    assert (tmp_path / "piped.csv").read_bytes() == (tmp_path / "tty.csv").read_bytes()


def test_simulate_shows_progress_on_a_terminal_and_none_when_piped(tmp_path):
    command = [sys.executable, "-m", "calibkit", "simulate", "--noise", "N1", "--candidates",
               "60", "--random-sets", "10", "--no-report"]
    piped = subprocess.run([*command, "--out", str(tmp_path / "piped")], capture_output=True,
                           text=True)
    assert piped.returncode == 0 and "set/s" not in piped.stderr and "%|" not in piped.stderr
    status, text = on_a_terminal([*command, "--out", str(tmp_path / "tty")])
    assert status == 0 and "simulate N1" in text and "%|" in text
