"""The live viewer of ``calibkit view`` (the console script, in a child process): it listens
on 127.0.0.1 only, serves the viewer page and the scene over its websocket, and SIGTERM ends
it with status 143, leaving no process and no listening port behind."""

from __future__ import annotations

import asyncio
import re
import signal
import socket
import subprocess
import sys
import threading
import urllib.request
from pathlib import Path

import psutil
import pytest
import umsgpack
from meshcat.servers.tree import walk

from calibkit.cli import main
from calibkit.robots.registry import load_robot
from calibkit.visual.live_server import is_loopback
from calibkit.visual.scene import SceneInputs, record_scene

SCRIPT = Path(sys.executable).with_name("calibkit")


def start_viewer(*options):
    """(process, URL, stderr lines, the thread that reads them) of a live ``calibkit view``
    run with ``options``; join the thread before reading the lines (they arrive after the
    process has ended)."""
    if not SCRIPT.exists():
        pytest.fail(f"{SCRIPT} missing: install calibkit into this environment (pip install -e .)")
    process = subprocess.Popen([str(SCRIPT), "view", *options], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    stderr: list[str] = []
    stderr_reader = threading.Thread(target=lambda: stderr.extend(process.stderr), daemon=True)
    stderr_reader.start()
    found: list[str] = []

    def read_url():
        for line in process.stdout:
            match = re.search(r"meshcat scene at (\S+)", line)
            if match:
                found.append(match.group(1))
                return

    reader = threading.Thread(target=read_url, daemon=True)
    reader.start()
    reader.join(timeout=120)
    if not found:
        process.kill()
        stderr_reader.join(timeout=10)
        pytest.fail(f"no URL printed; stderr: {''.join(stderr)}")
    return process, found[0], stderr, stderr_reader


def listening(process: psutil.Process) -> list:
    """Listening TCP addresses of ``process`` and its descendants."""
    addresses = []
    for member in [process, *process.children(recursive=True)]:
        addresses += [c.laddr for c in member.net_connections(kind="tcp")
                      if c.status == psutil.CONN_LISTEN]
    return addresses


async def first_scene_message(url: str) -> bytes:
    from tornado.websocket import websocket_connect

    connection = await websocket_connect(url.replace("http://", "ws://").split("/static")[0] + "/")
    message = await asyncio.wait_for(connection.read_message(), timeout=30)
    connection.close()
    return message


def test_live_viewer_is_local_serves_the_scene_and_ends_with_sigterm():
    occupied = socket.socket()  # meshcat's first port is taken: the viewer moves on quietly
    try:
        occupied.bind(("127.0.0.1", 7000))
        occupied.listen()
    except OSError:  # taken already
        pass
    try:
        process, url, stderr, stderr_reader = start_viewer("--robot", "ur5")
    finally:
        occupied.close()
    try:
        watched = psutil.Process(process.pid)
        addresses = listening(watched)
        port = int(url.rsplit(":", 1)[1].split("/")[0])
        assert url.startswith("http://127.0.0.1:")
        assert addresses and all(a.ip == "127.0.0.1" for a in addresses), addresses
        assert port in [a.port for a in addresses]
        page = urllib.request.urlopen(url, timeout=30).read().decode()
        assert "MeshCat" in page or "meshcat" in page
        # the websocket sends the recorded scene, first command first
        ur5 = load_robot("ur5")
        window, _ = record_scene(SceneInputs(robot=ur5,
                                             calibrated_values=ur5.chain.table.nominal()))
        recorded = next(item for node in walk(window.tree) for item in
                        (node.object, *node.properties, node.transform, node.animation)
                        if item is not None)
        first = asyncio.run(first_scene_message(url))
        assert first == recorded and umsgpack.unpackb(first)["path"] == "/meshcat"
        descendants = watched.children(recursive=True)
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=60) == 128 + signal.SIGTERM
    finally:
        if process.poll() is None:
            process.kill()
    stderr_reader.join(timeout=30)  # the last line may still be on its way from the pipe
    assert stderr == ["error: terminated\n"]  # one line, no traceback of the closed socket
    assert not [p for p in descendants if p.is_running()]
    with socket.socket() as probe:  # nothing listens on the port any more
        assert probe.connect_ex(("127.0.0.1", port)) != 0


def test_other_hosts_are_warned_about_and_bad_ones_refused(capsys):
    assert main(["view", "--robot", "ur5", "--host", "192.0.2.1"]) == 2  # TEST-NET-1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("warning:") and "without authentication" in err[0]
    assert err[1].startswith("error: --host 192.0.2.1: cannot listen there")
    assert len(err) == 2
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("::") and not is_loopback("10.0.0.1")


def test_closing_the_viewer_frees_its_port():
    """In a library process, close() stops listening (the CLI calls it on every way out)."""
    from meshcat.servers.tree import SceneTree

    from calibkit.visual.live_server import LiveViewer

    viewer = LiveViewer(SceneTree())
    with socket.create_connection(("127.0.0.1", viewer.port), timeout=10):
        pass
    viewer.close()
    with socket.socket() as probe:
        assert probe.connect_ex(("127.0.0.1", viewer.port)) != 0
