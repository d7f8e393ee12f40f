#!/usr/bin/env python3
"""Field switching as a control loop, with fmpy: a bang-bang controller with hysteresis holds the
angle between a dissimilar pair's line of centres and the field near a target by switching the
frequency between 100 kHz (the pair is unlike, Re K_A K_B* < 0: it turns perpendicular to the
field, the angle grows) and 10 MHz (above particle A's crossover the pair is like: it turns
towards the field, the angle falls). Saves a PNG of angle, frequency and DEP forces over time.

    python examples/python/field_switching.py [--fmu build/fmu/default/acdep-fmi2.fmu]
        [--fidelity spectral|dipole|dns|case] [--target 30] [--band 2] [--stop 0.5] [--step 0.005]
        [--out field_switching.png]

The FMU comes from `acdep fmu --out build/fmu/default` (FMI 2 or FMI 3 both work). By default
the run uses the spectral fidelity (the FMU parameter model.fidelity = "spectral": the same
physics as dns, exact for circles, multipole electric solution and spectral Stokes flow), which
takes a second or two for the default 0.5 s (measured: 1.6 s, Python start and the figure
included, 0.3 s of it the FMU steps) where dns would take minutes.
`--fidelity dipole` selects the point-dipole preview with the electrode-box corrections (about a
second; 1 to 5 % off dns). `--fidelity dns` selects the grid model (sharp-interface electric
solve, Maxwell stress, immersed-boundary Stokes flow): minutes for the same run on one core
(measured: 149 s of CPU with the dns defaults before the extrapolated resistance update, which
made dns 2 to 3 times faster). `--fidelity case` keeps the model of the FMU's case. A progress line is printed every
tenth of the run.
"""

import argparse
import pathlib
import sys
import time

import numpy as np

# FMU parameters of each --fidelity choice ("case": none, the FMU's own case).
FIDELITIES = {
    "spectral": {"model.fidelity": "spectral", "model.dipole_interactions": "isolated"},
    "dipole": {"model.fidelity": "dipole", "model.dipole_interactions": "box"},
    "dns": {"model.fidelity": "dns", "model.dipole_interactions": "isolated"},
    "case": {},
}

LOW, HIGH = 1e5, 1e7  # Hz: unlike (turns perpendicular) and like (turns parallel)


class Unit:
    """Minimal version-independent access to the acdep FMU through fmpy."""

    def __init__(self, path, parameters):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.md = read_model_description(path)
        self.v3 = self.md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=extract(path),
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="switching")
        self.fmu.instantiate()
        for name, value in parameters.items():  # before initialization: parameters are fixed after
            self.fmu.setString([self.vr[name]], [value])
        if self.v3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def set(self, name, value):
        (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)([self.vr[name]], [value])

    def get(self, names):
        """Values of scalar names; FMI 3 per-particle arrays are read as particle.<q>[i]."""
        out = []
        for n in names:
            if self.v3 and n.startswith("particle["):
                i, q = int(n[9:n.index("]")]) - 1, n[n.index("].") + 2:]
                out.append(self.fmu.getFloat64([self.vr["particle." + q]], nValues=2)[i])
            else:
                out.append((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)([self.vr[n]])[0])
        return out

    def step(self, t, h):
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def control(path, parameters, target, band, stop, step):
    unit = Unit(path, parameters)
    names = ["pair_angle", "particle[1].force_x", "particle[1].force_y",
             "particle[2].force_x", "particle[2].force_y"]
    frequency = unit.get(["field.frequency"])[0]
    rows = []
    n = int(round(stop / step))
    started = time.perf_counter()
    for k in range(n + 1):
        t = k * step
        angle, fax, fay, fbx, fby = unit.get(names)
        # bang-bang with hysteresis: only switch when the angle leaves [target - band, target + band]
        if angle > target + band:
            frequency = HIGH
        elif angle < target - band:
            frequency = LOW
        rows.append((t, angle, frequency, fax, fay, fbx, fby))
        if k > 0 and (k * 10) // n != ((k - 1) * 10) // n:  # a line per tenth of the run
            elapsed = time.perf_counter() - started
            print(f"t = {t:.4g} s ({100 * k // n} %): pair angle {angle:.2f} deg, "
                  f"{frequency:.0e} Hz; {elapsed:.1f} s elapsed, about "
                  f"{elapsed * (n - k) / k:.0f} s to go", flush=True)
        if k == n:
            break
        unit.set("field.frequency", frequency)
        unit.step(t, step)
    unit.close()
    return np.array(rows)


def plot(rows, target, band, out, fidelity):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = rows[:, 0] * 1e3
    fig, ax = plt.subplots(3, 1, sharex=True, figsize=(7, 8))
    ax[0].plot(t, rows[:, 1], label="pair angle")
    ax[0].axhspan(target - band, target + band, color="0.9", label="target band")
    ax[0].set_ylabel("angle to field (deg)")
    ax[0].legend()
    ax[1].step(t, rows[:, 2], where="post")
    ax[1].set_yscale("log")
    ax[1].set_ylabel("frequency (Hz)")
    ax[2].plot(t, rows[:, 3] * 1e9, label="A: $F_x$")
    ax[2].plot(t, rows[:, 4] * 1e9, label="A: $F_y$")
    ax[2].plot(t, rows[:, 5] * 1e9, "--", label="B: $F_x$")
    ax[2].plot(t, rows[:, 6] * 1e9, "--", label="B: $F_y$")
    ax[2].set_ylabel("DEP force (nN/m)")
    ax[2].set_xlabel("time (ms)")
    ax[2].legend(ncol=2)
    fig.suptitle(f"acdep FMU ({fidelity}): holding the pair angle by switching the field frequency")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


class HelpFormatter(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    """--help: the module's text as written, and every option's default."""


def main(argv=None):
    root = pathlib.Path(__file__).resolve().parents[2]
    p = argparse.ArgumentParser(description=__doc__, formatter_class=HelpFormatter)
    p.add_argument("--fmu", default=str(root / "build" / "fmu" / "default" / "acdep-fmi2.fmu"),
                   help="the FMU (from `acdep fmu --out DIR`; FMI 2 or FMI 3)")
    p.add_argument("--fidelity", choices=list(FIDELITIES), default="spectral",
                   help="model: spectral (default: the full physics, exact for circles, a few "
                        "seconds where dns takes minutes), dipole (point dipoles with the "
                        "electrode-box corrections, about 1 s), dns (the full model, about 2.5 min on one core) or case (the "
                        "FMU's own)")
    p.add_argument("--target", type=float, default=30.0, help="target pair angle (deg)")
    p.add_argument("--band", type=float, default=2.0, help="hysteresis half-width (deg)")
    p.add_argument("--stop", type=float, default=0.5, help="simulated time (s)")
    p.add_argument("--step", type=float, default=0.005, help="communication step (s)")
    p.add_argument("--out", default="field_switching.png", help="the PNG to write")
    a = p.parse_args(argv)
    rows = control(a.fmu, FIDELITIES[a.fidelity], a.target, a.band, a.stop, a.step)
    plot(rows, a.target, a.band, a.out, a.fidelity)
    switches = int(np.count_nonzero(np.diff(rows[:, 2])))
    late = rows[len(rows) // 2:, 1]
    print(f"{len(rows) - 1} steps ({a.fidelity}), {switches} switches; second half: angle "
          f"{late.min():.2f} to {late.max():.2f} deg (target {a.target} +- {a.band}); plot: {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
