"""Benchmark of ``pillarflow explore`` in Debian's Chromium: open, slider redraw, time slider.

Targets (issue 24): a 354 × 354 terrain run opens interactive in ≤ 3 s; a slider move on
the model view redraws in ≤ 200 ms; the terrain time slider shows a new snapshot in
≤ 300 ms per frame. Printed as measured against target, with the machine's load.

The 354 × 354 run is a synthetic ``terrain_run.nc`` of the solver's layout (an inclined
valley, a Gaussian flow moving down it over 40 snapshots, peak fields their maxima): what
is timed is the explorer reading and showing a run of that size, not the solver.

- *open*: from ``driver.get(…/terrain)`` to every figure rendered (BokehJS document live,
  its roots drawn), cold (the server's first session) and warm (a second session);
- *model redraw*: in the page, from setting the θ slider to the readout and curves
  showing the new value (a round trip: BokehJS → websocket → Python → ``predict`` →
  patch → BokehJS → the next animation frame);
- *time-slider frame*: the same for the terrain snapshot slider, 354 × 354 float32 image.

    .venv/bin/python benchmarks/bench_explore.py [--repeats 10] [--keep DIR]

Needs the explore extra (bokeh, selenium) and ``/usr/bin/chromium``, ``/usr/bin/chromedriver``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PILLARFLOW = (sys.executable, "-c", "import sys; from pillarflow.cli import main; sys.exit(main())")
N = 354
CELL_M = 5.0
N_SNAP = 40
TARGETS = {"open_s": 3.0, "model_redraw_ms": 200.0, "time_frame_ms": 300.0}
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--disable-dev-shm-usage",
         "--window-size=1500,1100")


def synthetic_run(out: Path) -> Path:
    """A 354 × 354 terrain_run.nc (+ summary.json) of the solver's variables."""
    import xarray as xr

    out.mkdir(parents=True, exist_ok=True)
    x = (np.arange(N) + 0.5) * CELL_M
    y = ((np.arange(N) + 0.5) * CELL_M)[::-1] - N * CELL_M / 2
    xx, yy = np.meshgrid(x, y)
    z = 1500.0 - 0.6 * xx + 0.002 * yy**2
    t = np.linspace(0.0, 120.0, N_SNAP)
    front = 100.0 + 12.0 * t
    h = np.exp(-((xx[None] - front[:, None, None]) / 120.0) ** 2
               - (yy[None] / 150.0) ** 2) * 2.0
    h = np.where(h > 1e-3, h, 0.0).astype(np.float32)
    u = (h > 0) * (20.0 * np.exp(-t / 80.0))[:, None, None].astype(np.float32)
    peak_h = h.max(axis=0)
    peak_u = u.max(axis=0)
    field = ("y_m", "x_m")
    arrival = np.where(peak_h > 0.01, np.argmax(h > 0.01, axis=0) * (t[1] - t[0]), -9999.0)
    summary = {"runout_m": 1500.0, "runout_x_m": 1600.0, "runout_y_m": 0.0,
               "max_pressure_kPa": float((200.0 * peak_u**2 / 1e3).max())}
    ds = xr.Dataset(
        {"elevation_m": (field, z), "peak_thickness_m": (field, peak_h.astype(float)),
         "peak_speed_m_s": (field, peak_u.astype(float)),
         "peak_pressure_kPa": (field, (200.0 * peak_u.astype(float)**2 / 1e3)),
         "travel_time_s": (field, arrival), "final_thickness_m": (field, h[-1].astype(float)),
         "snapshot_thickness_m": (("snapshot_time_s", *field), h),
         "snapshot_speed_m_s": (("snapshot_time_s", *field), u)},
        coords={"y_m": y, "x_m": x, "snapshot_time_s": t},
        attrs={"cell_size_m": CELL_M, "summary_json": json.dumps(summary)})
    ds.to_netcdf(out / "terrain_run.nc", engine="h5netcdf")
    (out / "summary.json").write_text(json.dumps(summary))
    return out


def driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for f in FLAGS:
        opts.add_argument(f)
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)


READY = ("return (window.Bokeh && Bokeh.documents && Bokeh.documents.length > 0 && "
         "Bokeh.documents[0].roots().length > 0 && "
         "document.querySelectorAll('.bk-Column, .bk-Row').length > 0 && "
         "Bokeh.index && Object.keys(Bokeh.index).length >= 0) ? true : false")

# In-page timing: set a model's value, wait (per animation frame) until a Div's text
# changes, return the elapsed milliseconds.
ROUND_TRIP = """
const [slider, div, value, done] = [arguments[0], arguments[1], arguments[2], arguments[3]];
const doc = Bokeh.documents[0];
const s = doc.get_model_by_name(slider), d = doc.get_model_by_name(div);
const before = d.text;
const t0 = performance.now();
s.value = value;
function poll() {
  if (d.text !== before) {
    requestAnimationFrame(() => done(performance.now() - t0));
  } else if (performance.now() - t0 > 20000) { done(-1); } else { setTimeout(poll, 1); }
}
poll();
"""


def open_time(drv, url: str) -> float:
    t0 = time.perf_counter()
    drv.get(url)
    while not drv.execute_script(READY):
        if time.perf_counter() - t0 > 120:
            raise RuntimeError(f"{url} did not render in 120 s")
        time.sleep(0.02)
    # every figure's canvas drawn
    while drv.execute_script("return document.readyState") != "complete":
        time.sleep(0.02)
    return time.perf_counter() - t0


def renderer_cpu_s(drv) -> float:
    """CPU time of the page's renderer main thread so far [s] (Chrome's ``ThreadTime``)."""
    metrics = drv.execute_cdp_cmd("Performance.getMetrics", {})["metrics"]
    return float(next(m["value"] for m in metrics if m["name"] == "ThreadTime"))


def round_trips(drv, slider: str, div: str, values: list[float]) -> list[float]:
    out = []
    drv.set_script_timeout(30)
    for v in values:
        ms = drv.execute_async_script(ROUND_TRIP, slider, div, v)
        if ms < 0:
            raise RuntimeError(f"{slider} = {v}: {div} did not change within 20 s")
        out.append(float(ms))
    return out


def server_side(run: Path, repeats: int) -> dict[str, float]:
    """CPU time of the thread (``time.thread_time``, steadier than wall time on a loaded
    machine) of the server's part: reading the run, building the terrain document and
    serialising it, one model-slider callback, one time-slider callback [s]."""
    from bokeh.document import Document

    from pillarflow.explore.app import Context, build_view
    from pillarflow.explore.loaders import load_paths

    def cpu(fn) -> float:
        t = time.thread_time()
        fn()
        return time.thread_time() - t

    out: dict[str, float] = {}
    holder: dict[str, object] = {}
    out["read"] = cpu(lambda: holder.update(ctx=Context(load_paths([str(run)]), run)))
    ctx = holder["ctx"]
    docs = {}

    def build(view: str) -> None:
        doc = Document()
        doc.add_root(build_view(ctx, view)[1])
        doc.to_json()
        docs[view] = doc

    out["terrain_build_cold"] = cpu(lambda: build("terrain"))
    out["terrain_build_warm"] = cpu(lambda: build("terrain"))
    build("model")
    theta = docs["model"].select_one({"name": "theta_deg"})
    tsl = docs["terrain"].select_one({"name": "terrain_time"})
    moves = [cpu(lambda k=k: setattr(theta, "value", 29.0 + 0.1 * (k % 10) + 0.05))
             for k in range(repeats)]
    frames = [cpu(lambda k=k: setattr(tsl, "value", k % N_SNAP)) for k in range(repeats)]
    out["model_callback"] = statistics.median(moves)
    out["time_callback"] = statistics.median(frames)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=10, help="slider moves timed per slider")
    ap.add_argument("--keep", type=Path, default=None,
                    help="folder for the synthetic run (default: a temporary one)")
    args = ap.parse_args(argv)
    work = args.keep or Path(tempfile.mkdtemp(prefix="bench_explore_"))
    t0 = time.perf_counter()
    run = synthetic_run(work / "run354")
    print(f"synthetic {N}x{N} run, {N_SNAP} snapshots: {time.perf_counter() - t0:.2f} s to "
          f"write ({(run / 'terrain_run.nc').stat().st_size / 2**20:.1f} MiB)")
    t0 = time.perf_counter()
    proc = subprocess.Popen([*PILLARFLOW, "explore", "--no-browser",
                             "--json", str(run)], stdout=subprocess.PIPE, text=True)
    try:
        info = json.loads(proc.stdout.readline())
        start_s = time.perf_counter() - t0
        url = info["url"]
        drv = driver()
        try:
            drv.execute_cdp_cmd("Performance.enable", {})
            cold = open_time(drv, url + "terrain")
            open_cpu = renderer_cpu_s(drv)  # a fresh browser: the whole open
            warm = open_time(drv, url + "terrain")
            drv.execute_cdp_cmd("Performance.enable", {})
            snaps = [float(i % N_SNAP) for i in range(3, 3 + args.repeats)]
            c0 = renderer_cpu_s(drv)
            frames = round_trips(drv, "terrain_time", "terrain_snapshot_readout", snaps)
            frame_cpu = (renderer_cpu_s(drv) - c0) / len(snaps)
            open_time(drv, url + "model")
            drv.execute_cdp_cmd("Performance.enable", {})
            thetas = [29.0 + 0.1 * (i % 10) + (0.05 if i % 2 else 0.0)
                      for i in range(1, args.repeats + 1)]
            c0 = renderer_cpu_s(drv)
            model = round_trips(drv, "theta_deg", "readout", thetas)
            model_cpu = (renderer_cpu_s(drv) - c0) / len(thetas)
        finally:
            drv.quit()
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    cpu = server_side(run, args.repeats)
    load = os.getloadavg()
    print(f"machine: {os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / "
          f"{load[2]:.1f} (1 / 5 / 15 min)")
    print(f"server start (imports, reading the run, listening): {start_s:.2f} s")
    rows = [("open 354x354 terrain run, cold session [s]", cold, TARGETS["open_s"]),
            ("open 354x354 terrain run, warm session [s]", warm, TARGETS["open_s"]),
            ("model slider redraw, median [ms]", statistics.median(model),
             TARGETS["model_redraw_ms"]),
            ("model slider redraw, max [ms]", max(model), TARGETS["model_redraw_ms"]),
            ("terrain time-slider frame, median [ms]", statistics.median(frames),
             TARGETS["time_frame_ms"]),
            ("terrain time-slider frame, max [ms]", max(frames), TARGETS["time_frame_ms"])]
    print("server side, CPU time of the thread (load-independent part):")
    print(f"  read the run {cpu['read']:.3f} s; build + serialise the terrain document "
          f"{cpu['terrain_build_cold']:.3f} s cold, {cpu['terrain_build_warm']:.3f} s warm; "
          f"model-slider callback {1e3 * cpu['model_callback']:.1f} ms; time-slider callback "
          f"{1e3 * cpu['time_callback']:.1f} ms (medians of {args.repeats})")
    print("in the browser (wall time, Chromium and the server sharing the machine):")
    print(f"{'measure':48s} {'measured':>10s} {'target':>8s}  verdict")
    for name, value, target in rows:
        verdict = "met" if value <= target else "MISSED"
        print(f"{name:48s} {value:10.3g} {target:8.3g}  {verdict}")
    print("CPU cost, server thread + the page's renderer main thread (Chrome ThreadTime): the "
          "part that does not grow with the load; a lower bound of the idle-machine latency:")
    cost = [("open 354x354 terrain run, cold [s]", cpu["read"] + cpu["terrain_build_cold"]
             + open_cpu, TARGETS["open_s"]),
            ("model slider redraw [ms]", 1e3 * (cpu["model_callback"] + model_cpu),
             TARGETS["model_redraw_ms"]),
            ("terrain time-slider frame [ms]", 1e3 * (cpu["time_callback"] + frame_cpu),
             TARGETS["time_frame_ms"])]
    for name, value, target in cost:
        verdict = "within" if value <= target else "over"
        print(f"{name:48s} {value:10.3g} {target:8.3g}  {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
