"""Issue 6, item 3 (first half): results do not depend on the communication step. With internal
steps capped at dt = solver.max_step = 1e-4 s, communication steps of 1, 10 and 100 dt reach the
same state to within the internal (time-integration) tolerance, estimated by a run with all step
limits halved; the FMU's time follows the importer's communication points without drift."""

import numpy as np
import pytest

from acdep_fmu import Instance, fmu_path

DT = 1e-4
T_END = 0.05


def run(version, k, refine=1.0):
    u = Instance(fmu_path("dipole", version))
    u.initialize(
        **{
            "solver.max_step": DT / refine,
            "solver.max_displacement_cells": 0.1 / refine,
            "solver.max_gap_fraction": 0.2 / refine,
        }
    )
    h = k * DT
    n = round(T_END / h)
    for i in range(n):
        u.do_step(i * h, h)
    out, steps, time = u.outputs(), u.steps(), u.get("time")
    u.free()
    return out, steps, time, n


@pytest.mark.parametrize("version", [2, 3])
def test_one_ten_and_hundred_internal_steps_per_communication_step_agree(version):
    base, steps1, time1, n1 = run(version, 1)
    assert steps1 >= n1  # at least one internal step per communication step
    x0 = np.array([-5.303300858899107e-6, 5.303300858899107e-6])
    travelled = np.max(np.abs(base[:2] - x0))
    assert travelled > 5e-7  # the particles did move
    # The internal tolerance: the time-integration error of the base run, estimated from a run
    # with every step limit halved. AB2 is second order, so the base run's own error is about
    # 4/3 of |base - fine|; two runs whose internal steps are cut at different communication
    # points each carry an error of that size, so they differ by at most ~8/3 of it: 3x below.
    fine, _, _, _ = run(version, 1, refine=2.0)
    n_particles = 2
    positions = slice(0, 2 * n_particles)
    scale = np.maximum(np.abs(base), 1e-300)
    tiny = np.abs(base) < 1e-9 * np.max(np.abs(base))
    position_tolerance = np.max(np.abs(fine[positions] - base[positions]))
    relative_tolerance = np.max(np.where(tiny, 0.0, np.abs(fine - base) / scale))
    assert 0.0 < position_tolerance < 1e-3 * travelled  # a meaningful, small integration error
    for k in (10, 100):
        out, steps, time, n = run(version, k)
        assert time == pytest.approx(T_END, abs=1e-15)
        assert steps >= k * n // 10  # several internal steps per communication step
        # Positions (the first 2N values: x then y of every particle).
        assert np.max(np.abs(out[positions] - base[positions])) <= 3.0 * position_tolerance
        # Every output (forces, velocities, K, angle), relative to its own size.
        deviation = np.max(np.where(tiny, 0.0, np.abs(out - base) / scale))
        assert deviation <= 3.0 * relative_tolerance + 1e-12


@pytest.mark.parametrize("version", [2, 3])
def test_no_time_drift_and_small_mismatch_of_the_communication_point_is_tolerated(version):
    u = Instance(fmu_path("dipole", version))
    u.initialize()
    h = 0.1 / 3  # not representable: accumulating t += h drifts from n*h
    t = 0.0
    for i in range(30):
        u.do_step(t, h)
        t += h
    # The FMU's time is the importer's last t + h, whatever rounding the importer's sum has.
    assert u.get("time") == t
    # A mismatch of a relative 1e-12 is tolerated, a larger one is an error.
    u.do_step(t * (1 + 1e-12), h)
    t = t * (1 + 1e-12) + h
    with pytest.raises(Exception):
        u.do_step(t + 1e-3, h)
    assert "does not match the FMU's time" in u.messages()
    u.free()
