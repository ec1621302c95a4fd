"""A recording renders in real headless Chromium (DESIGN.md section 5)."""

from __future__ import annotations

import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) != 0


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from lfd_drake.scenarios import models_tour
    from lfd_drake.systems.recording import Recording

    out = tmp_path_factory.mktemp("rec")
    config = models_tour.Config(duration_s=0.2)
    with Recording(camera_xyz=(-0.9, -2.9, 2.3), target_xyz=(1.0, 0.0, 0.8)) as rec:
        port = rec.meshcat.port()
        models_tour.simulate(config, 0, perturb=False, recording=rec)
        path = rec.save(out / "recording.html")
    return path, port


def test_recording_is_self_contained_and_server_closed(recording):
    path, port = recording
    html = path.read_text()
    assert len(html) > 100_000
    assert "localhost:" not in html.split("<script")[0]
    import gc

    gc.collect()
    assert _port_free(port), f"meshcat still listening on {port}"


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (CI installs it)")
def test_recording_renders_in_headless_chromium(recording, tmp_path):
    from PIL import Image

    path, _ = recording
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=angle",
           "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--disable-dev-shm-usage",
           f"--user-data-dir={tempfile.mkdtemp()}", "--window-size=1280,800",
           "--timeout=6000", f"--screenshot={shot}", Path(path).as_uri()]
    # Not under `unshare -n`: Chromium's zygote fails there on this machine; the flags above
    # keep it off the network. `--timeout` (real time) rather than `--virtual-time-budget`:
    # budgets of 2000 ms and more hung with Drake's animated recordings here.
    subprocess.run(cmd, capture_output=True, timeout=150)
    assert shot.is_file(), "chromium wrote no screenshot"
    image = np.asarray(Image.open(shot).convert("RGB"))
    colours = np.unique(image.reshape(-1, 3), axis=0)
    assert len(colours) > 100, f"blank render: {len(colours)} colours"
