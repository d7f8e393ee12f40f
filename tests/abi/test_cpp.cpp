// C++ test of acdep.hpp (RAII + exceptions over the C ABI), compiled against the INSTALLED
// headers and library (tests/abi/run.sh).
//
// Usage: test_cpp CASE_DIR   (the directory holding dipole_pair.toml)
//
// Checks every wrapper member on its happy path, that every failure throws acdep::Error with the
// C status and message, copy = clone evolving identically, move semantics, save/restore round
// trip continuing bit-identically, and 8 objects advanced in 8 std::threads bit-identical to the
// same 8 run one after another. Prints "N passed, M failed".
#include <acdep.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace {

int passed = 0;
int failed = 0;

void check(bool ok, const std::string& what) {
    if (ok) {
        ++passed;
    } else {
        ++failed;
        std::fprintf(stderr, "FAIL: %s\n", what.c_str());
    }
}

// `body` throws acdep::Error with status `want` and a message starting with `function`.
void expect_error(AcdepStatus want, const char* function, const std::function<void()>& body,
                  const std::string& what) {
    try {
        body();
        check(false, what + ": no exception");
    } catch (const acdep::Error& e) {
        check(e.status() == want, what + ": status " + e.status_name() + ", expected " +
                                      acdep_status_name(want) + " (" + e.what() + ")");
        check(std::strncmp(e.what(), function, std::strlen(function)) == 0,
              what + ": message '" + e.what() + "'");
    } catch (const std::exception& e) {
        check(false, what + ": unexpected exception " + e.what());
    }
}

bool same(const std::vector<acdep::Particle>& a, const std::vector<acdep::Particle>& b) {
    return a.size() == b.size() &&
           std::memcmp(a.data(), b.data(), a.size() * sizeof(acdep::Particle)) == 0;
}

std::string read_text(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
}

std::string dipole_path;
std::string dipole_toml;

void test_basics() {
    acdep::check_abi();
    check(acdep::version() == ACDEP_VERSION, "version " + acdep::version());

    auto sim = acdep::Simulation::from_toml(dipole_toml);
    check(static_cast<bool>(sim), "owns a handle");
    check(sim.particle_count() == 2, "two particles");
    check(sim.time() == 0.0 && sim.steps_taken() == 0, "fresh");
    check(std::fabs(sim.pair_angle() - 45.0) < 1e-9, "45 degrees");
    auto f = sim.field();
    check(f.amplitude == 5e4 && f.frequency == 1e5, "field");
    auto r = sim.step();
    check(r.dt > 0.0 && sim.time() == r.dt && sim.steps_taken() == 1, "one step");
    sim.advance_to(0.005);
    check(sim.time() == 0.005, "advance_to lands exactly");
    auto p = sim.particles();
    check(p.size() == 2 && std::isfinite(p[0].force_x) && p[0].cm_re > 0.0 && p[1].cm_re < 0.0,
          "particles and CM factors at 100 kHz");
    std::vector<acdep::Particle> reused(7);
    sim.particles(reused);
    check(same(p, reused), "particles into a reused vector");

    // Same case from a file and from a Config: identical evolution.
    auto from_file = acdep::Simulation::from_file(dipole_path);
    acdep::Config config = acdep::Config::defaults();
    check(config.fidelity == ACDEP_FIDELITY_DNS && config.domain.width == 100e-6 &&
              config.field.frequency == 1e5 && config.particles.empty(),
          "Config::defaults");
    config.fidelity = ACDEP_FIDELITY_DIPOLE;  // the variant of dipole_pair.toml
    config.domain.width = 40e-6;
    config.domain.height = 40e-6;
    config.domain.cells_per_radius = 8.0;
    config.particles = {{-5.303300858899107e-6, -5.303300858899107e-6, 5e-6, 2.55, 1e-2, 0.0},
                        {5.303300858899107e-6, 5.303300858899107e-6, 5e-6, 2.55, 2e-4, 0.0}};
    auto from_config = acdep::Simulation::from_config(config);
    auto reference = acdep::Simulation::from_toml(dipole_toml);
    for (auto* s : {&from_file, &from_config, &reference}) s->advance_to(0.005);
    check(same(from_file.particles(), reference.particles()), "file == TOML text");
    check(same(from_config.particles(), reference.particles()), "Config == TOML text");

    auto dns = acdep::Simulation::default_case();
    check(dns.particle_count() == 2 && std::fabs(dns.pair_angle() - 45.0) < 1e-9, "default case");
}

void test_errors() {
    expect_error(ACDEP_STATUS_INVALID_CONFIG, "acdep_sim_create_from_toml",
                 [] { acdep::Simulation::from_toml("nonsense = ["); }, "garbage TOML");
    expect_error(ACDEP_STATUS_IO, "acdep_sim_create_from_file",
                 [] { acdep::Simulation::from_file("/nonexistent/case.toml"); }, "missing file");
    expect_error(ACDEP_STATUS_INVALID_CONFIG, "acdep_sim_create_from_config",
                 [] { acdep::Simulation::from_config(acdep::Config::defaults()); },
                 "Config without particles");
    acdep::Config bad = acdep::Config::defaults();
    bad.fidelity = static_cast<AcdepFidelity>(42);
    bad.particles = {{0.0, 0.0, 5e-6, 2.55, 1e-2, 0.0}};
    expect_error(ACDEP_STATUS_INVALID_ARGUMENT, "acdep_sim_create_from_config",
                 [&] { acdep::Simulation::from_config(bad); }, "unknown fidelity");

    auto sim = acdep::Simulation::from_toml(dipole_toml);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    expect_error(ACDEP_STATUS_INVALID_ARGUMENT, "acdep_sim_set_field",
                 [&] { sim.set_field(nan, 1e5); }, "NaN amplitude");
    expect_error(ACDEP_STATUS_INVALID_ARGUMENT, "acdep_sim_set_field",
                 [&] { sim.set_field(1e4, -1.0); }, "negative frequency");
    expect_error(ACDEP_STATUS_INVALID_ARGUMENT, "acdep_sim_advance_to",
                 [&] { sim.advance_to(-1.0); }, "time in the past");
    expect_error(ACDEP_STATUS_INVALID_STATE, "acdep_sim_restore_state",
                 [&] { sim.restore_state(std::vector<std::uint8_t>(64, 0x42)); }, "garbage blob");
    expect_error(ACDEP_STATUS_NULL_POINTER, "acdep_sim_restore_state",
                 [&] { sim.restore_state(nullptr, 0); }, "NULL blob");
    check(sim.field().amplitude == 5e4, "field unchanged after errors");

    // A moved-from object is empty: its calls throw, its destructor is harmless.
    acdep::Simulation moved = std::move(sim);
    check(!sim && static_cast<bool>(moved), "move transfers the handle");
    expect_error(ACDEP_STATUS_NULL_POINTER, "acdep_sim_time", [&] { (void)sim.time(); },
                 "moved-from object");
    expect_error(ACDEP_STATUS_NULL_POINTER, "acdep_sim_clone",
                 [&] { acdep::Simulation copy(sim); }, "copy of a moved-from object");
    AcdepSim* raw = moved.release();
    check(raw != nullptr && !moved, "release");
    acdep::Simulation adopted(raw);
    check(adopted.particle_count() == 2, "adopt a raw handle");
}

void test_copy_and_state() {
    auto a = acdep::Simulation::from_toml(dipole_toml);
    a.advance_to(0.004);
    a.set_field(4e4, 3e6);
    auto blob = a.save_state();
    acdep::Simulation copy = a;  // clone
    auto b = acdep::Simulation::from_toml(dipole_toml);
    b.restore_state(blob);
    check(b.time() == a.time() && b.field().frequency == 3e6, "restored time and field");
    for (auto* s : {&a, &copy, &b}) s->advance_to(0.012);
    check(same(a.particles(), copy.particles()) && a.steps_taken() == copy.steps_taken(),
          "copy evolves bit-identically");
    check(same(a.particles(), b.particles()), "restored state continues bit-identically");
    acdep::Simulation assigned = acdep::Simulation::from_toml(dipole_toml);
    assigned = a;  // copy assignment clones
    assigned.set_field(5e4, 1e5);
    assigned.advance_to(0.02);
    a.advance_to(0.02);
    check(!same(a.particles(), assigned.particles()), "a copy is independent");
}

void test_threads() {
    constexpr int n = 8;
    auto job = [](acdep::Simulation& sim, double frequency) {
        sim.set_field(5e4, frequency);
        for (int k = 1; k <= 4; ++k) sim.advance_to(0.003 * k);
    };
    std::vector<acdep::Simulation> serial, parallel;
    std::vector<double> frequency;
    for (int i = 0; i < n; ++i) {
        serial.push_back(acdep::Simulation::from_toml(dipole_toml));
        parallel.push_back(acdep::Simulation::from_toml(dipole_toml));
        frequency.push_back(1e5 * std::pow(100.0, i / double(n - 1)));
    }
    for (int i = 0; i < n; ++i) job(serial[i], frequency[i]);
    std::vector<std::thread> threads;
    std::vector<std::string> errors(n);
    for (int i = 0; i < n; ++i) {
        threads.emplace_back([&, i] {
            try {
                job(parallel[i], frequency[i]);
            } catch (const std::exception& e) {
                errors[i] = e.what();
            }
        });
    }
    for (auto& t : threads) t.join();
    int identical = 0;
    for (int i = 0; i < n; ++i) {
        check(errors[i].empty(), "thread " + std::to_string(i) + ": " + errors[i]);
        bool ok = parallel[i].time() == serial[i].time() &&
                  same(parallel[i].particles(), serial[i].particles());
        identical += ok;
        check(ok, "thread " + std::to_string(i) + " bit-identical to serial");
    }
    check(!same(serial[0].particles(), serial[n - 1].particles()), "the jobs differ");
    std::printf("  threads: %d of %d objects bit-identical to serial\n", identical, n);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s CASE_DIR\n", argv[0]);
        return 2;
    }
    dipole_path = std::string(argv[1]) + "/dipole_pair.toml";
    dipole_toml = read_text(dipole_path);
    try {
        test_basics();
        test_errors();
        test_copy_and_state();
        test_threads();
    } catch (const std::exception& e) {
        check(false, std::string("unexpected exception: ") + e.what());
    }
    std::printf("c++: %d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
