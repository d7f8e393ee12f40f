"""Issue 6, item 1: fmpy validate and fmutool -check find no problems in any of the FMUs; the
archives are deflate-compressed with forward-slash paths, the binary where each standard wants
it, the case in resources/ and documentation inside."""

import subprocess
import sys
import zipfile
import pathlib

import pytest
from fmpy.validation import validate_fmu

from acdep_fmu import fmu_path, read_model_description

KINDS = ["default", "dipole", "three"]
ALL = [(k, v) for k in KINDS for v in (2, 3)]
FMUTOOL = pathlib.Path(sys.executable).with_name("fmutool")


@pytest.mark.parametrize("kind,version", ALL)
def test_fmpy_validate_finds_no_problem(kind, version):
    problems = validate_fmu(str(fmu_path(kind, version)))
    assert problems == []


@pytest.mark.parametrize("kind,version", ALL)
def test_fmutool_check_finds_no_problem(kind, version):
    run = subprocess.run(
        [str(FMUTOOL), "-input", str(fmu_path(kind, version)), "-check"],
        capture_output=True, text=True, timeout=120,
    )
    out = run.stdout + run.stderr
    assert run.returncode == 0, out
    assert f"compliant with FMI-{version}.0" in out, out
    assert f"No semantic error against the FMI-{version} standard" in out, out
    bad = [l for l in out.splitlines() if "ERROR" in l or "WARNING" in l]
    assert bad == [], out


@pytest.mark.parametrize("kind,version", ALL)
def test_archive_layout(kind, version):
    path = fmu_path(kind, version)
    platform = "linux64" if version == 2 else "x86_64-linux"
    with zipfile.ZipFile(path) as z:
        infos = {i.filename: i for i in z.infolist()}
        for name in ["modelDescription.xml", f"binaries/{platform}/acdep.so",
                     "resources/case.toml", "documentation/index.html"]:
            assert name in infos, name
            assert infos[name].compress_type == zipfile.ZIP_DEFLATED, name
        assert all("\\" not in n for n in infos)
        docs = z.read("documentation/index.html").decode()
        assert "field.frequency" in docs and "resources/case.toml" in docs
        assert "Errors are always passed to the logger" in docs
    md = read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == "acdep"
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert md.coSimulation.canGetAndSetFMUstate
    assert md.coSimulation.canSerializeFMUstate
    assert not md.coSimulation.canBeInstantiatedOnlyOncePerProcess
    units = {u.name for u in md.unitDefinitions}
    assert {"V/m", "Hz", "m", "m/s", "rad", "rad/s", "N/m", "N"} <= units


def test_particle_count_is_fixed_per_fmu():
    md2 = read_model_description(str(fmu_path("three", 2)))
    names = {v.name for v in md2.modelVariables}
    assert "particle[3].force_x" in names and "particle[4].x" not in names
    assert "pair_angle" not in names  # only for two particles
    md3 = read_model_description(str(fmu_path("three", 3)))
    x = next(v for v in md3.modelVariables if v.name == "particle.x")
    assert [d.start for d in x.dimensions] == [3]
    md = read_model_description(str(fmu_path("default", 2)))
    assert "pair_angle" in {v.name for v in md.modelVariables}
