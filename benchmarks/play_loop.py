"""Tick time of ``autoop play``'s loop (autoop.teleop.play) on one core with the browser view on, per robot
and policy: the scripted operator, and the shipped model (asynchronous planning, as ``autoop play`` runs it).

The session process is pinned to one core (every thread of it, as ``taskset -c 0`` does), torch on
one thread; the loop keeps real time (it sleeps to hold 50 Hz; the sleep is not counted in a tick). The
browser view's server and drawing run in their own process (autoop.teleop.browser_view), which, like a real
headless Chromium (the participant's page: on a lab machine it runs on the participant's own computer),
connected and drawing throughout, is pinned to the other core; the session only puts a small message on a
queue, at most 25 times a second. Rows without the viewer are the reference. The loop
holds 50 Hz when the p99 tick is under 20 ms; ``late`` counts ticks that overran their 20 ms slot. ``cpu``
is the loop thread's own CPU time per tick (``time.thread_time`` from one observer call to the next: what
the loop needs of its core); ``wait`` the time per tick the loop thread was ready to run but waited for its
core while something else ran there (the run-queue wait of ``/proc/thread-self/schedstat``). A tick is about
its compute (``cpu``) plus this wait, plus any wait for the interpreter lock (another thread of the process).

    python benchmarks/play_loop.py [--seconds 10] [--robots bdx,g1] [--no-browser]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / "autoop" / "checkpoints" / "default"
BUDGET_MS = 20.0


class _CpuClock:
    """An observer: the loop thread's CPU time (ms) from one tick to the next."""

    def __init__(self) -> None:
        self.last, self.ms, self.wait_ms = None, [], []

    def __call__(self, info) -> None:
        now = time.thread_time(), _run_queue_wait_s()
        if self.last is not None:
            self.ms.append(1e3 * (now[0] - self.last[0]))
            self.wait_ms.append(1e3 * (now[1] - self.last[1]))
        self.last = now


def _run_queue_wait_s() -> float:
    """How long this thread has waited, ready, for a CPU (s; Linux schedstat; NaN elsewhere)."""
    try:
        return int(Path("/proc/thread-self/schedstat").read_text().split()[1]) * 1e-9
    except (OSError, IndexError, ValueError):
        return float("nan")


def measure(embodiment: str, policy: str, seconds: float, viewer, policies
            ) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    from autoop.teleop import ScriptedDevice, ScriptEvent
    from autoop.teleop.play import PlayConfig, run_play, standard_persons

    device = ScriptedDevice([ScriptEvent(0.0, "axis", "left_stick_y", 0.3),
                             ScriptEvent(seconds / 2, "axis", "left_stick_y", -0.3)])
    cfg = PlayConfig(embodiment=embodiment, mood="happy", policy=policy, seconds=seconds, realtime=True)
    cpu = _CpuClock()
    report = run_play(cfg, device, standard_persons(), policies, observers=[viewer, cpu] if viewer else [cpu])
    return np.asarray(report.tick_ms[5:]), report.late_ticks, np.asarray(cpu.ms[5:]), np.asarray(cpu.wait_ms[5:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--robots", default="bdx,g1")
    ap.add_argument("--no-browser", action="store_true", help="serve the view but connect no browser")
    args = ap.parse_args()
    torch.set_num_threads(1)
    from autoop.eval.rollout import ScriptedPolicy
    from autoop.teleop.browser_view import BrowserView
    from autoop.teleop.play_setup import model_policy

    policies = {"scripted": ScriptedPolicy(), "model": model_policy(CHECKPOINT, realtime=True, seed=0)}
    view = BrowserView(port=0)
    pw = browser = None
    chromium = shutil.which("chromium")
    if chromium and not args.no_browser:
        from playwright.sync_api import sync_playwright

        pw = sync_playwright().start()
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--use-gl=swiftshader",
                                                                    "--enable-unsafe-swiftshader"])
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.goto(view.url())
        page.wait_for_selector("canvas", timeout=60_000)
    cores = sorted(os.sched_getaffinity(0))
    _pin(os.getpid(), {cores[0]})  # this process (the session: every thread of it) on one core
    for pid in _children():  # the view's process, the Playwright driver, Chromium: every thread of each
        if pid != os.getpid():
            _pin(pid, set(cores[1:]) or {cores[0]})
    print(f"load average {os.getloadavg()[0]:.2f}; session on core {cores[0]}; browser "
          f"{'connected' if browser else 'not connected'}")
    print("| robot | policy | viewer | ticks | p50 ms | p99 ms | max ms | late | 50 Hz (p99 < 20 ms) | cpu p50 ms "
          "| cpu p99 ms | wait p99 ms |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    try:
        for robot in args.robots.split(","):
            for policy in ("scripted", "model"):
                for name, viewer in (("none", None), ("browser", view)):
                    ms, late, cpu, wait = measure(robot, policy, args.seconds, viewer, policies)
                    p50, p99 = np.percentile(ms, 50), np.percentile(ms, 99)
                    print(f"| {robot} | {policy} | {name} | {len(ms)} | {p50:.2f} | {p99:.2f} | {ms.max():.1f} | "
                          f"{late} | {'yes' if p99 < BUDGET_MS else 'no'} | {np.percentile(cpu, 50):.2f} | "
                          f"{np.percentile(cpu, 99):.2f} | {np.percentile(wait, 99):.2f} |", flush=True)
    finally:
        view.close()
        print(f"browser view: the session sent {view.frames_sent} frames, the view's process drew "
              f"{view.frames_drawn}")
        if browser is not None:
            browser.close()
            pw.stop()


def _pin(pid: int, cpus: set[int]) -> None:
    """Every thread of ``pid`` on ``cpus`` (``sched_setaffinity(pid)`` alone moves only its main thread; a
    thread started before keeps its mask)."""
    for tid in os.listdir(f"/proc/{pid}/task"):
        with contextlib.suppress(OSError):  # the thread ended meanwhile
            os.sched_setaffinity(int(tid), cpus)


def _children() -> list[int]:
    """Every process below this one (the Playwright driver and Chromium's processes)."""
    out, todo = [], [os.getpid()]
    while todo:
        pid = todo.pop()
        try:
            kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
        except OSError:
            continue
        out += [int(k) for k in kids]
        todo += [int(k) for k in kids]
    return out


if __name__ == "__main__":
    main()
