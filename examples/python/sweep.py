#!/usr/bin/env python3
"""A parameter sweep of acdep FMU runs on a Dask cluster: field frequency x initial pair angle.

Each run starts the dissimilar pair at the given angle to the field (same centre distance as in
the FMU's case), holds the frequency, and records the pair angle reached at the stop time. The
runs are spread over the cluster's workers; each worker instantiates the FMU once and reuses the
instance for all its runs (fmi Reset between runs). The FMU file is sent to the workers with the
tasks, so the same code runs on a LocalCluster (default) and on a real cluster
(--scheduler tcp://host:8786). Results go to a CSV and a heat-map PNG; a line is printed as
each run finishes.

    python examples/python/sweep.py [--fmu build/fmu/default/acdep-fmi2.fmu] [--workers 2]
        [--fidelity spectral|dipole|dns|case] [--scheduler ADDRESS]
        [--frequencies 1e5 3e5 1e6 3e6 1e7] [--angles 15 30 45 60 75]
        [--stop 0.1] [--step 0.01] [--csv sweep.csv] [--png sweep.png]

By default the runs use the spectral fidelity (the FMU parameter model.fidelity = "spectral": the
same physics as dns, exact for circles), about 0.3 s per default run on a worker (measured: the 25
runs in 5.0 s on 2 workers, the cluster's start included) where dns would take minutes.
`--fidelity dipole` selects the point-dipole preview with the electrode-box corrections (well
under a second per run; 1 to 5 % off dns). `--fidelity dns` selects the grid model
(sharp-interface electric solve, Maxwell stress, immersed-boundary Stokes flow): up to 40 s of
CPU per default run (measured: 37 s for 1e5 Hz from 45 degrees with the dns defaults before the
extrapolated resistance update, which made dns 2 to 3 times faster), minutes for the 25. `--fidelity case` keeps the model of the FMU's case.
"""

import argparse
import csv
import hashlib
import math
import os
import pathlib
import sys
import tempfile
import time

# FMU parameters of each --fidelity choice ("case": none, the FMU's own case).
FIDELITIES = {
    "spectral": {"model.fidelity": "spectral", "model.dipole_interactions": "isolated"},
    "dipole": {"model.fidelity": "dipole", "model.dipole_interactions": "box"},
    "dns": {"model.fidelity": "dns", "model.dipole_interactions": "isolated"},
    "case": {},
}


def _instance(fmu_bytes):
    """This worker's FMU instance for these FMU bytes, created on first use and kept."""
    from distributed import get_worker
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    worker = get_worker()
    cache = getattr(worker, "_acdep_fmus", None)
    if cache is None:
        cache = worker._acdep_fmus = {}
    key = hashlib.sha256(fmu_bytes).hexdigest()
    if key not in cache:
        path = pathlib.Path(tempfile.mkdtemp(prefix="acdep-sweep-")) / "model.fmu"
        path.write_bytes(fmu_bytes)
        md = read_model_description(str(path))
        v3 = md.fmiVersion.startswith("3")
        cls = FMU3Slave if v3 else FMU2Slave
        fmu = cls(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=f"sweep-{os.getpid()}")
        fmu.instantiate()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        cache[key] = {"fmu": fmu, "v3": v3, "vr": vr, "runs": 0, "pid": os.getpid()}
    return cache[key]


def run_one(fmu_bytes, parameters, frequency, angle_deg, stop, step):
    """One run on this worker's reused instance; returns a result row."""
    started = time.perf_counter()
    inst = _instance(fmu_bytes)
    fmu, v3, vr = inst["fmu"], inst["v3"], inst["vr"]
    fmu.reset()  # back to the instantiated state: parameters can be set again
    for name, value in parameters.items():
        fmu.setString([vr[name]], [value])
    get = fmu.getFloat64 if v3 else fmu.getReal
    set_ = fmu.setFloat64 if v3 else fmu.setReal
    if v3:
        x0, y0 = get([vr["particle.x0"]], nValues=2), get([vr["particle.y0"]], nValues=2)
    else:
        x0 = get([vr["particle[1].x0"], vr["particle[2].x0"]])
        y0 = get([vr["particle[1].y0"], vr["particle[2].y0"]])
    # same centre and distance, line of centres at angle_deg to the field (y axis)
    cx, cy = (x0[0] + x0[1]) / 2, (y0[0] + y0[1]) / 2
    d = math.hypot(x0[1] - x0[0], y0[1] - y0[0])
    a = math.radians(angle_deg)
    dx, dy = 0.5 * d * math.sin(a), 0.5 * d * math.cos(a)
    xs, ys = [cx - dx, cx + dx], [cy - dy, cy + dy]
    if v3:
        set_([vr["particle.x0"], vr["particle.y0"]], xs + ys)
        set_([vr["field.frequency"]], [frequency])
        fmu.enterInitializationMode(startTime=0.0)
    else:
        set_([vr["particle[1].x0"], vr["particle[2].x0"], vr["particle[1].y0"], vr["particle[2].y0"]],
             xs + ys)
        set_([vr["field.frequency"]], [frequency])
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    n = int(round(stop / step))
    for k in range(n):
        fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
    final = get([vr["pair_angle"]])[0]
    steps = (fmu.getInt64 if v3 else fmu.getInteger)([vr["diagnostics.internal_steps"]])[0]
    fmu.terminate()
    inst["runs"] += 1
    return {"frequency": frequency, "initial_angle": angle_deg, "final_angle": final,
            "change": final - angle_deg, "internal_steps": steps, "worker_pid": inst["pid"],
            "run_on_instance": inst["runs"], "wall_s": round(time.perf_counter() - started, 3)}


def sweep(fmu_path, parameters, frequencies, angles, stop, step, scheduler=None, workers=2):
    from distributed import Client, LocalCluster, as_completed

    if scheduler:
        client, cluster = Client(scheduler), None
    else:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        data = client.scatter(pathlib.Path(fmu_path).read_bytes(), broadcast=True)
        futures = [client.submit(run_one, data, parameters, f, a, stop, step, pure=False)
                   for f in frequencies for a in angles]
        # One line per finished run, in the order they finish; the rows keep the sweep's order.
        started = time.perf_counter()
        for done, future in enumerate(as_completed(futures), start=1):
            r = future.result()
            print(f"[{done}/{len(futures)}] {r['frequency']:.0e} Hz, start {r['initial_angle']:g} "
                  f"deg -> {r['final_angle']:.2f} deg ({r['internal_steps']} steps, "
                  f"{r['wall_s']:.1f} s on worker {r['worker_pid']}); "
                  f"{time.perf_counter() - started:.1f} s elapsed", flush=True)
        rows = client.gather(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows


def write_csv(rows, path):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def heat_map(rows, frequencies, angles, path, stop, fidelity):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    grid = np.full((len(angles), len(frequencies)), np.nan)
    for r in rows:
        grid[angles.index(r["initial_angle"]), frequencies.index(r["frequency"])] = r["change"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lim = np.nanmax(np.abs(grid)) or 1.0
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="coolwarm", vmin=-lim, vmax=lim)
    ax.set_xticks(range(len(frequencies)), [f"{f:.0e}" for f in frequencies])
    ax.set_yticks(range(len(angles)), [f"{a:g}" for a in angles])
    ax.set_xlabel("field frequency (Hz)")
    ax.set_ylabel("initial pair angle (deg)")
    fig.colorbar(im, label=f"angle change after {stop:g} s (deg)")
    ax.set_title(f"acdep FMU sweep ({fidelity}): > 0 turns perpendicular, < 0 turns to the field")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """--help: the module's text as written, and every option's default."""


def main(argv=None):
    root = pathlib.Path(__file__).resolve().parents[2]
    p = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("--fmu", default=str(root / "build" / "fmu" / "default" / "acdep-fmi2.fmu"),
                   help="the FMU (from `acdep fmu --out DIR`; FMI 2 or FMI 3)")
    p.add_argument("--fidelity", choices=list(FIDELITIES), default="spectral",
                   help="model: spectral (default: the full physics, exact for circles, about "
                        "0.3 s per run where dns takes 40 s), dipole (point dipoles with the "
                        "electrode-box corrections, well under a second per run), dns (the full model, about 40 s per default "
                        "run on one core) or case (the FMU's own)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler; without it, a "
                                       "LocalCluster of --workers processes")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    p.add_argument("--frequencies", type=float, nargs="+", default=[1e5, 3e5, 1e6, 3e6, 1e7],
                   help="field frequencies (Hz)")
    p.add_argument("--angles", type=float, nargs="+", default=[15, 30, 45, 60, 75],
                   help="initial angles between the line of centres and the field (deg)")
    p.add_argument("--stop", type=float, default=0.1, help="simulated time of each run (s)")
    p.add_argument("--step", type=float, default=0.01, help="communication step (s)")
    p.add_argument("--csv", default="sweep.csv", help="the CSV of the results to write")
    p.add_argument("--png", default="sweep.png", help="the heat map to write")
    a = p.parse_args(argv)
    rows = sweep(a.fmu, FIDELITIES[a.fidelity], a.frequencies, a.angles, a.stop, a.step,
                 a.scheduler, a.workers)
    write_csv(rows, a.csv)
    heat_map(rows, a.frequencies, a.angles, a.png, a.stop, a.fidelity)
    workers = {r["worker_pid"] for r in rows}
    reused = max(r["run_on_instance"] for r in rows)
    print(f"{len(rows)} runs ({a.fidelity}) on {len(workers)} workers (up to {reused} runs per "
          f"FMU instance); csv: {a.csv}; heat map: {a.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
