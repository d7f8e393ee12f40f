"""FMU messages name the FMU's own variables, 1-based as the variables are (`particle[1].radius`
in FMI 2, element 1 of the array `particle.radius`, written `particle.radius[1]`, in FMI 3),
never the 0-based case keys (`particles[0].radius`); every case key is a parameter or an input
except the two the documentation names; the parameters added for the case keys
model.dipole_interactions, solver.electric_warm_start, solver.resistance_reuse_distance,
solver.resistance_reuse_gap_fraction, solver.stokes_warm_start and solver.resistance_update
reach the kernel: an FMU run with them set is bit-identical
to the C ABI run of the case file with those keys."""

import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from acdep_fmu import CSim, Instance, case_text, fmu_path

ERROR = 3
H = 0.005


def status_of(call):
    try:
        call()
    except FMICallException as e:
        return e.status
    return 0


def particle(version, name, i):
    """The FMU's name of particle i's (1-based) quantity `name` in messages."""
    return f"particle[{i}].{name}" if version == 2 else f"particle.{name}[{i}]"


def set_particle(u, name, i, value):
    """Sets particle i's (1-based) `name`, keeping the other particles' values."""
    if u.version == 2:
        u.set(f"particle[{i}].{name}", value)
    else:
        values = list(u.get(f"particle.{name}"))
        values[i - 1] = value
        u.set(f"particle.{name}", values)


def end_initialization(u):
    if u.version == 2:
        u.fmu.setupExperiment(startTime=0.0)
        u.fmu.enterInitializationMode()
    else:
        u.fmu.enterInitializationMode(startTime=0.0)
    return status_of(lambda: u.fmu.exitInitializationMode())


@pytest.mark.parametrize("version", [2, 3])
def test_an_invalid_particle_parameter_is_reported_under_its_fmu_name(version):
    u = Instance(fmu_path("dipole", version))
    set_particle(u, "radius", 1, -1e-6)
    assert end_initialization(u) == ERROR
    message = u.messages()
    assert f"invalid value of `{particle(version, 'radius', 1)}`" in message, message
    assert "particles[" not in message, message
    u.fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_overlapping_particles_are_named_one_based(version):
    u = Instance(fmu_path("dipole", version))
    x0 = u.get("particle[1].x0" if version == 2 else "particle.x0")
    y0 = u.get("particle[1].y0" if version == 2 else "particle.y0")
    x1 = x0 if version == 2 else x0[0]
    y1 = y0 if version == 2 else y0[0]
    set_particle(u, "x0", 2, x1 + 1e-6)
    set_particle(u, "y0", 2, y1)
    assert end_initialization(u) == ERROR
    message = u.messages()
    whole = ["particle[1]", "particle[2]"] if version == 2 else ["particle.*[1]", "particle.*[2]"]
    assert f"`{whole[0]}` and `{whole[1]}` overlap" in message, message
    assert f"invalid value of `{particle(version, 'x0', 2)}`" in message, message
    assert "particles[" not in message, message
    u.fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_a_rejected_value_names_the_element_that_was_set(version):
    u = Instance(fmu_path("three", version))
    assert status_of(lambda: set_particle(u, "conductivity", 3, float("nan"))) == ERROR
    assert f"`{particle(version, 'conductivity', 3)}`" in u.messages(), u.messages()
    assert status_of(lambda: u.set("solver.resistance_reuse_distance", -0.5)) == ERROR
    assert "-1 for the fidelity's default" in u.messages()
    assert status_of(lambda: u.set("model.dipole_interactions", "boxed")) == ERROR
    assert "`model.dipole_interactions`" in u.messages() and "`box`" in u.messages()
    u.fmu.freeInstance()


NEW_PARAMETERS = {
    "model.dipole_interactions": ("String", "isolated"),
    "solver.electric_warm_start": ("Boolean", True),
    "solver.resistance_reuse_distance": ("Real", -1.0),
    "solver.resistance_reuse_gap_fraction": ("Real", -1.0),
    "solver.stokes_warm_start": ("Boolean", False),
    "solver.resistance_update": ("String", "quadratic"),
    "solver.mobility": ("String", "auto"),
}


@pytest.mark.parametrize("version", [2, 3])
def test_the_case_keys_are_parameters_except_the_run_keys(version):
    u = Instance(fmu_path("dipole", version), instantiate=False)
    parameters = {v.name: v for v in u.md.modelVariables if v.causality == "parameter"}
    for name, (kind, start) in NEW_PARAMETERS.items():
        v = parameters[name]
        assert v.variability == "fixed"
        assert v.type == (kind if version == 2 or kind != "Real" else "Float64")
        # fmpy gives the start values as the model description's text
        if kind == "Real":
            assert float(v.start) == start
        else:
            assert str(v.start).lower() == str(start).lower()
    assert not any(n.startswith("run.") for n in (v.name for v in u.md.modelVariables))
    with zipfile.ZipFile(fmu_path("dipole", version)) as z:
        docs = z.read("documentation/index.html").decode()
    assert "<code>run.duration</code>" in docs and "<code>run.output_interval</code>" in docs


def with_keys(text, model=(), solver=()):
    """The case text with keys (`key = value` lines) set in its [model] and [solver] tables:
    an existing line of the key is replaced, else the line is added after the header."""
    lines = text.splitlines()
    for header, keys in (("[model]", model), ("[solver]", solver)):
        if not keys:
            continue
        if header not in lines:
            lines += ["", header]
        start = lines.index(header) + 1
        end = next((i for i in range(start, len(lines)) if lines[i].startswith("[")), len(lines))
        for key_line in keys:
            key = key_line.split("=")[0].strip()
            found = [i for i in range(start, end) if lines[i].split("=")[0].strip() == key]
            if found:
                lines[found[0]] = key_line
            else:
                lines.insert(start, key_line)
                end += 1
    return "\n".join(lines) + "\n"


def run_fmu(kind, version, steps, **parameters):
    u = Instance(fmu_path(kind, version))
    u.initialize(**parameters)
    for k in range(steps):
        u.do_step(k * H, H)
    out = u.outputs()
    got = {name: u.get(name) for name in parameters}
    u.free()
    return out, got


def run_c(text, steps):
    """The same run through the C ABI, to the same communication points (an internal step ends
    at each, so the points are part of the computation)."""
    sim = CSim(text)
    # The FMU's k-th communication point is t + h = k H + H, which is not always (k + 1) H in
    # floating point (0.030000000000000002 against 0.03 for k = 5): one ulp of end time changes
    # the last internal step, so the reference takes the FMU's points.
    for k in range(steps):
        sim.advance_to(k * H + H)
    out = sim.outputs()
    sim.free()
    return out


@pytest.mark.parametrize("version", [2, 3])
def test_box_interactions_and_resistance_reuse_reach_the_kernel(version):
    parameters = {
        "model.dipole_interactions": "box",
        "solver.resistance_reuse_distance": 0.2,
        "solver.resistance_reuse_gap_fraction": 0.5,
        "solver.resistance_update": "linear",
    }
    out, got = run_fmu("dipole", version, 6, **parameters)
    assert got == parameters
    text = with_keys(case_text("dipole"), model=['dipole_interactions = "box"'],
                     solver=["resistance_reuse_distance = 0.2",
                             "resistance_reuse_gap_fraction = 0.5",
                             'resistance_update = "linear"'])
    reference = run_c(text, 6)
    assert np.array_equal(out.view(np.uint64), reference.view(np.uint64))
    isolated, _ = run_fmu("dipole", version, 6)
    assert not np.array_equal(out, isolated)  # the box corrections change the motion


def test_electric_warm_start_reaches_the_kernel():
    # The default FMU is "dns" (warm starts apply to its electric solve); two 0.2 ms steps.
    # Warm starts are the default since issue 16, so the parameter is set to cold solves, and the
    # Stokes warm starts (off by default) on; the run must equal the C ABI's with those keys.
    u = Instance(fmu_path("default", 2))
    u.initialize(**{"solver.electric_warm_start": False, "solver.stokes_warm_start": True})
    assert u.get("solver.electric_warm_start") in (False, 0)
    assert u.get("solver.stokes_warm_start") in (True, 1)
    u.do_step(0.0, 2e-4)
    u.do_step(2e-4, 2e-4)
    out = u.outputs()
    u.free()
    sim = CSim(with_keys(case_text("default"),
                         solver=["electric_warm_start = false", "stokes_warm_start = true"]))
    sim.advance_to(2e-4)
    sim.advance_to(4e-4)
    reference = sim.outputs()
    sim.free()
    assert np.array_equal(out.view(np.uint64), reference.view(np.uint64))
