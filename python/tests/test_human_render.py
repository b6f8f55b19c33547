"""render_mode="human": a real window on a real X display (Xvfb where no desktop is;
CI installs it, and with CI set a missing Xvfb fails instead of skipping)."""

import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

import mixrl


@pytest.fixture(scope="module")
def display():
    """An X display for the module's tests: the session's own, else an Xvfb started here."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    if shutil.which("Xvfb") is None:
        if os.environ.get("CI"):
            pytest.fail("CI is set but Xvfb is not installed (apt-get install xvfb)")
        pytest.skip("no display and no Xvfb")
    number = 90 + os.getpid() % 100
    server = subprocess.Popen(
        ["Xvfb", f":{number}", "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    socket = f"/tmp/.X11-unix/X{number}"
    for _ in range(100):
        if os.path.exists(socket) or server.poll() is not None:
            break
        time.sleep(0.05)
    assert server.poll() is None, f"Xvfb :{number} did not start"
    os.environ["DISPLAY"] = f":{number}"
    try:
        yield os.environ["DISPLAY"]
    finally:
        del os.environ["DISPLAY"]
        server.terminate()
        server.wait(timeout=10)


def test_the_window_shows_each_step_s_frame(display):
    env = mixrl.parallel_env(seed=3, render_mode="human", max_cycles=3)
    assert env.metadata["render_modes"] == ["human", "rgb_array"]
    assert env.metadata["render_fps"] == pytest.approx(2.0)  # 5 simulator steps of 0.1 s
    env.reset(seed=3)
    start = env._window.shown()
    frame = env._env.render()
    assert start is not None and start.shape == frame.shape and start.dtype == np.uint8
    assert np.array_equal(start, frame)
    assert env.render() is None
    env.step({a: np.array([1.0, 0.5], dtype=np.float32) for a in env.agents})
    moved = env._window.shown()
    assert np.array_equal(moved, env._env.render())
    assert not np.array_equal(moved, start)  # the agents moved and left trails
    env.close()
    assert env._window.shown() is None


def test_pettingzoo_render_test(display):
    from pettingzoo.test import render_test

    render_test(lambda render_mode=None: mixrl.env(seed=0, render_mode=render_mode))


def test_no_display_is_a_clear_error(monkeypatch):
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(var, raising=False)
    if sys.platform.startswith(("win", "darwin")):
        pytest.skip("macOS and Windows always have a display")
    with pytest.raises(mixrl.MixrlError, match="no display to open a window on .*xvfb-run"):
        mixrl.parallel_env(render_mode="human")


def test_no_pygame_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # `import pygame` raises ImportError
    with pytest.raises(mixrl.MixrlError, match="needs pygame, which is not installed: pip install pygame"):
        mixrl.parallel_env(render_mode="human")


def test_an_unknown_render_mode_names_the_keyword():
    with pytest.raises(ValueError, match="render_mode: 'window' is not one of None, 'human', 'rgb_array'"):
        mixrl.parallel_env(render_mode="window")
