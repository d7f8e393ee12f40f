"""Issue 6, item 4: 8 instances in 8 threads agree bit for bit with serial runs; 1000
load/instantiate/free/unload cycles of the library neither crash nor leak."""

import concurrent.futures
import resource

import numpy as np
import pytest

from acdep_fmu import Instance, fmu_path

FREQUENCIES = [1e5, 2e5, 5e5, 1e6, 2e6, 5e6, 1e7, 2e7]


def run(version, frequency, index):
    u = Instance(fmu_path("dipole", version), name=f"worker{index}")
    u.initialize(**{"field.frequency": frequency})
    for i in range(10):
        u.do_step(i * 0.005, 0.005)
    out = u.outputs()
    u.free()
    return out


@pytest.mark.parametrize("version", [2, 3])
def test_eight_instances_in_eight_threads_agree_with_serial_runs(version):
    serial = [run(version, f, i) for i, f in enumerate(FREQUENCIES)]
    with concurrent.futures.ThreadPoolExecutor(max_workers=8) as pool:
        parallel = list(pool.map(lambda a: run(version, *a), [(f, i) for i, f in enumerate(FREQUENCIES)]))
    for s, p in zip(serial, parallel):
        assert np.array_equal(s.view(np.uint64), p.view(np.uint64))
    # different inputs did give different results (the comparison is not vacuous)
    assert not np.array_equal(serial[0], serial[-1])


def rss_kib():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


@pytest.mark.parametrize("version", [2, 3])
def test_a_thousand_load_instantiate_free_unload_cycles(version):
    path = fmu_path("dipole", version)

    def cycle(first, n):
        for i in range(first, first + n):
            u = Instance(path)  # loads the shared library (dlopen) and instantiates
            if i % 100 == 0:  # every 100th instance also initializes and steps
                u.initialize()
                u.do_step(0.0, 1e-3)
                u.fmu.terminate()
            u.fmu.freeInstance()  # frees the instance and unloads the library (dlclose)

    cycle(0, 100)  # warm up allocator and caches
    before = rss_kib()
    cycle(100, 900)
    after = rss_kib()
    # 900 cycles: a leak of one instance (case, layout, strings: > 10 KiB) per cycle would show
    # as > 9 MiB; allow 4 MiB of allocator noise.
    assert after - before < 4096, f"RSS grew by {after - before} KiB over 900 cycles"
