"""Issue 6, item 3 (first half): results do not depend on the communication step. With internal
steps capped at dt = solver.max_step = 1e-4 s, communication steps of 1, 10 and 100 dt reach the
same state; the FMU's time follows the importer's communication points without drift."""

import numpy as np
import pytest

from acdep_fmu import Instance, fmu_path

DT = 1e-4
T_END = 0.05


def run(version, k):
    u = Instance(fmu_path("dipole", version))
    u.initialize(**{"solver.max_step": DT})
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
    for k in (10, 100):
        out, steps, time, n = run(version, k)
        assert time == pytest.approx(T_END, abs=1e-15)
        assert steps >= k * n // 10  # several internal steps per communication step
        # Cutting the internal steps at the communication points changes a second-order scheme's
        # result by O(dt^2) relative; observed ~5e-14 m against ~1.3e-6 m travelled (4e-8).
        # Positions (first 4N/2 values: x then y of every particle) agree to 1e-6 of the travel.
        n_particles = 2
        positions = slice(0, 2 * n_particles)
        assert np.max(np.abs(out[positions] - base[positions])) < 1e-6 * travelled
        # Every output (forces, velocities, K, angle) agrees to a relative 1e-6.
        scale = np.maximum(np.abs(base), 1e-30)
        close = np.abs(out - base) <= 1e-6 * scale + 1e-300
        tiny = np.abs(base) < 1e-9 * np.max(np.abs(base))
        assert np.all(close | tiny)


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
