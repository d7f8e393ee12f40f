"""The spectral fidelity through both FMUs (tests/fmu/cases/spectral_pair.toml, no grid keys):
FMI 2 = FMI 3 = C ABI bit for bit over steps with a frequency switch, FMU state get/set and
serialization into a fresh instance reproduce the run bit for bit, instances in parallel threads
agree with serial runs, the pair turns as the physics says (unlike at 100 kHz), and a run into
contact (the direct mobility solve, then the resistance path) agrees across FMUs, the C ABI and a
serialized state."""

import concurrent.futures

import numpy as np
import pytest

from acdep_fmu import CSim, Instance, case_text, fmu_path

H = 5e-3


def run(version, steps=4, switch_at=2, frequency=1e7, name="acdep"):
    u = Instance(fmu_path("spectral", version), name=name)
    u.initialize()
    for i in range(steps):
        if i == switch_at:
            u.set("field.frequency", frequency)
        u.do_step(i * H, H)
    out = u.outputs()
    u.free()
    return out


def continue_in_a_fresh_instance(version, blob, start, steps, switch_at, frequency=1e7):
    """A serialized FMU state restored into a fresh instance, which then takes steps `start` to
    `steps` of `run` (the frequency switched before step `switch_at`); its outputs."""
    fresh = Instance(fmu_path("spectral", version))
    fresh.initialize()
    restored = fresh.deserialize(blob)
    fresh.set_state(restored)
    for i in range(start, steps):
        if i == switch_at:
            fresh.set("field.frequency", frequency)
        fresh.do_step(i * H, H)
    out = fresh.outputs()
    fresh.free_state(restored)
    fresh.free()
    return out


def same_bits(a, b):
    return np.array_equal(np.asarray(a).view(np.uint64), np.asarray(b).view(np.uint64))


def test_fmi2_fmi3_and_the_c_abi_agree_bit_for_bit():
    o2, o3 = run(2), run(3)
    sim = CSim(case_text("spectral"))
    for i in range(4):  # the same communication points as the FMUs
        if i == 2:
            sim.set_field(sim.field()[0], 1e7)
        sim.advance_to(i * H + H)
    reference = sim.outputs()
    sim.free()
    assert np.all(np.isfinite(o2))
    assert same_bits(o2, o3) and same_bits(o2, reference)


def test_the_unlike_pair_turns_away_from_the_field_at_100_khz():
    u = Instance(fmu_path("spectral", 2))
    u.initialize()
    start = u.get("pair_angle")
    u.do_step(0.0, 0.05)
    end = u.get("pair_angle")
    u.free()
    assert abs(start - 45.0) < 1e-9 and end > 80.0


@pytest.mark.parametrize("version", [2, 3])
def test_state_get_set_and_serialization_reproduce_the_run(version):
    reference = run(version)
    u = Instance(fmu_path("spectral", version))
    u.initialize()
    u.do_step(0.0, H)
    u.do_step(H, H)
    state = u.get_state()
    blob = u.serialize(state)
    u.do_step(2 * H, H)  # a detour, undone by set_state
    u.set_state(state)
    u.set("field.frequency", 1e7)
    u.do_step(2 * H, H)
    u.do_step(3 * H, H)
    assert same_bits(u.outputs(), reference)
    u.free_state(state)
    u.free()
    assert same_bits(continue_in_a_fresh_instance(version, blob, 2, 4, 2), reference)


@pytest.mark.parametrize("version", [2, 3])
def test_instances_in_parallel_threads_agree_with_serial_runs(version):
    frequencies = [1e5, 1e6, 3e6, 1e7]
    serial = [run(version, frequency=f, name=f"serial{i}") for i, f in enumerate(frequencies)]
    with concurrent.futures.ThreadPoolExecutor(max_workers=4) as pool:
        parallel = list(
            pool.map(lambda a: run(version, frequency=a[1], name=f"thread{a[0]}"), enumerate(frequencies))
        )
    for s, p in zip(serial, parallel):
        assert same_bits(s, p)
    assert not np.array_equal(serial[0], serial[-1])


@pytest.mark.parametrize("version", [2, 3])
def test_into_contact_the_fmus_and_the_c_abi_agree_and_a_state_restores(version):
    """Over 0.15 s the pair comes into contact (from about 0.08 s): the stepper's direct mobility
    solve (solver.mobility = "auto") gives way to the resistance path of the implicit contact
    step. Both FMUs and the C ABI agree bit for bit across that switch and a frequency switch, and
    a state serialized in contact continues bit-identically in a fresh instance."""
    steps, switch_at, saved_at = 30, 20, 18
    reference = run(version, steps=steps, switch_at=switch_at)
    sim = CSim(case_text("spectral"))
    for i in range(steps):
        if i == switch_at:
            sim.set_field(sim.field()[0], 1e7)
        # The FMU's step ends at t + h as the importer passes them, i H + H, which can differ
        # from (i + 1) H by a unit in the last place (i = 5, 6, 9, ...): a different end time moves
        # the last internal step, and the runs then differ by about 1e-9.
        sim.advance_to(i * H + H)
    assert same_bits(reference, sim.outputs())
    sim.free()
    u = Instance(fmu_path("spectral", version))
    u.initialize()
    for i in range(saved_at):
        u.do_step(i * H, H)
    assert u.get("diagnostics.active_contacts") > 0, "the pair is in contact when saved"
    state = u.get_state()
    blob = u.serialize(state)
    u.free_state(state)
    u.free()
    assert same_bits(continue_in_a_fresh_instance(version, blob, saved_at, steps, switch_at), reference)
