"""Issue 6, item 3 (second half): FMU state save/restore, serialize/deserialize in a fresh process
and rollback after a failed step reproduce an uninterrupted run bit for bit."""

import pathlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from acdep_fmu import Instance, fmu_path

H = 0.005


def advance(u, t0, n, frequency=None):
    if frequency is not None:
        u.set("field.frequency", frequency)
    for i in range(n):
        u.do_step(t0 + i * H, H)
    return t0 + n * H


def uninterrupted(version):
    u = Instance(fmu_path("dipole", version))
    u.initialize()
    t = advance(u, 0.0, 6)
    t = advance(u, t, 6, frequency=1e5)
    out = u.outputs()
    u.free()
    return out


@pytest.mark.parametrize("version", [2, 3])
def test_save_and_restore_reproduce_the_run(version):
    reference = uninterrupted(version)
    u = Instance(fmu_path("dipole", version))
    u.initialize()
    t = advance(u, 0.0, 6)
    state = u.get_state()
    advance(u, t, 6, frequency=1e5)
    first = u.outputs()
    # Go back and do it again, also with a different detour in between.
    u.set_state(state)
    advance(u, t, 3, frequency=3e6)
    u.set_state(state)
    u.set("field.frequency", 1e7)
    advance(u, t, 6, frequency=1e5)
    second = u.outputs()
    u.free_state(state)
    u.free()
    assert np.array_equal(first.view(np.uint64), reference.view(np.uint64))
    assert np.array_equal(second.view(np.uint64), reference.view(np.uint64))


@pytest.mark.parametrize("version", [2, 3])
def test_serialized_state_restores_in_a_fresh_process(version, tmp_path):
    reference = uninterrupted(version)
    u = Instance(fmu_path("dipole", version))
    u.initialize()
    t = advance(u, 0.0, 6)
    state = u.get_state()
    data = u.serialize(state)
    u.free_state(state)
    u.free()
    assert data[:8] == b"ACDEPFMU"
    (tmp_path / "state.bin").write_bytes(data)
    script = textwrap.dedent(f"""
        import sys, numpy as np
        sys.path.insert(0, {str(pathlib.Path(__file__).parent)!r})
        from acdep_fmu import Instance
        u = Instance({str(fmu_path("dipole", version))!r})
        # deserialize into a freshly instantiated, uninitialized instance
        state = u.deserialize(open({str(tmp_path / "state.bin")!r}, "rb").read())
        u.set_state(state)
        u.set("field.frequency", 1e5)
        for i in range(6):
            u.do_step({t!r} + i * {H!r}, {H!r})
        np.save({str(tmp_path / "out.npy")!r}, u.outputs())
        u.free_state(state)
        u.free()
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    restored = np.load(tmp_path / "out.npy")
    assert np.array_equal(restored.view(np.uint64), reference.view(np.uint64))


@pytest.mark.parametrize("version", [2, 3])
def test_corrupt_or_foreign_state_bytes_are_rejected_with_a_message(version):
    u = Instance(fmu_path("dipole", version))
    u.initialize()
    state = u.get_state()
    data = u.serialize(state)
    for bad in (data[:-3], b"XXXXXXXX" + data[8:], data[:8] + b"\x09" + data[9:]):
        with pytest.raises(Exception):
            u.deserialize(bad)
    assert "truncated" in u.messages() or "trailing" in u.messages()
    assert "not a serialized acdep FMU state" in u.messages()
    assert "version" in u.messages()
    # A state of another FMU (other case, other token) is refused.
    other = Instance(fmu_path("three", version))
    with pytest.raises(Exception):
        other.deserialize(data)
    assert "belongs to another FMU" in other.messages()
    other.fmu.freeInstance()
    u.free_state(state)
    u.free()


@pytest.mark.parametrize("version", [2, 3])
def test_rollback_after_a_failed_step_is_bit_identical(version):
    reference = uninterrupted(version)
    u = Instance(fmu_path("dipole", version))
    u.initialize()
    t = advance(u, 0.0, 6)
    state = u.get_state()
    u.set("field.frequency", 1e5)
    u.do_step(t, H)
    # A failing step: its communication point is not the FMU's time.
    with pytest.raises(Exception):
        u.do_step(t + 0.5, H)
    assert "does not match" in u.messages()
    # Roll back to the saved state and redo the interval.
    u.set_state(state)
    advance(u, t, 6, frequency=1e5)
    out = u.outputs()
    u.free_state(state)
    u.free()
    assert np.array_equal(out.view(np.uint64), reference.view(np.uint64))
