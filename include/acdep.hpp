// acdep.hpp: header-only C++ wrapper over the C ABI of acdep (acdep.h).
//
// RAII ownership of the simulation handle and exceptions for failures: every C call whose
// status is not ACDEP_STATUS_OK throws acdep::Error, which carries the status and the library's
// message. C++17. Written by hand over the generated acdep.h; it holds no logic of its own beyond
// ownership, buffer sizing and error conversion.
//
// Threads: as in C, separate acdep::Simulation objects may be used from different threads at the
// same time; one object must not be used from two threads at once without a lock.
#ifndef ACDEP_HPP
#define ACDEP_HPP

#include "acdep.h"

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace acdep {

/// A failed acdep call: the status and the library's message.
class Error : public std::runtime_error {
public:
    Error(AcdepStatus status, const std::string& message)
        : std::runtime_error(message), status_(status) {}

    /// The status the C function returned.
    AcdepStatus status() const noexcept { return status_; }

    /// The status's name, e.g. "ACDEP_STATUS_INVALID_ARGUMENT".
    const char* status_name() const noexcept { return acdep_status_name(status_); }

private:
    AcdepStatus status_;
};

namespace detail {
/// Throws acdep::Error unless `status` is ACDEP_STATUS_OK; the message comes from the handle when
/// there is one, else from the calling thread's slot.
inline void check(AcdepStatus status, const AcdepSim* sim = nullptr) {
    if (status == ACDEP_STATUS_OK) {
        return;
    }
    const char* message = sim != nullptr ? acdep_sim_last_error(sim) : acdep_last_error();
    throw Error(status, message != nullptr ? message : "");
}
}  // namespace detail

/// The library version, e.g. "0.1.0".
inline std::string version() { return acdep_version(); }

/// Throws unless the loaded library has the ABI this header was written for.
inline void check_abi() {
    if (acdep_abi_version() != ACDEP_ABI_VERSION) {
        throw Error(ACDEP_STATUS_UNSUPPORTED_VERSION,
                    "acdep: the loaded library has ABI version " +
                        std::to_string(acdep_abi_version()) + " but acdep.hpp was built for " +
                        std::to_string(ACDEP_ABI_VERSION));
    }
}

using Particle = AcdepParticle;
using ParticleSpec = AcdepParticleSpec;
using StepReport = AcdepStepReport;

/// A case built in code: the C configuration struct plus the particle array it points to.
struct Config {
    AcdepFidelity fidelity = ACDEP_FIDELITY_DNS;
    AcdepDomain domain{};
    AcdepFluid fluid{};
    AcdepField field{};
    std::vector<ParticleSpec> particles;

    /// The default case's domain, fluid, field and fidelity; no particles.
    static Config defaults() {
        AcdepConfig c{};
        detail::check(acdep_config_init(&c, sizeof c));
        Config config;
        config.fidelity = static_cast<AcdepFidelity>(c.fidelity);
        config.domain = c.domain;
        config.fluid = c.fluid;
        config.field = c.field;
        return config;
    }

    /// The C struct, pointing into `particles` (valid while this Config lives unchanged).
    AcdepConfig to_c() const {
        AcdepConfig c{};
        detail::check(acdep_config_init(&c, sizeof c));
        c.fidelity = fidelity;
        c.domain = domain;
        c.fluid = fluid;
        c.field = field;
        c.particles = particles.empty() ? nullptr : particles.data();
        c.particle_count = particles.size();
        return c;
    }
};

/// The applied AC field.
struct Field {
    double amplitude;  ///< peak, V/m
    double frequency;  ///< Hz
};

/// An owned simulation handle. Copying clones the simulation (an independent copy that evolves
/// identically); moving transfers the handle and leaves the source empty (its calls throw
/// ACDEP_STATUS_NULL_POINTER).
class Simulation {
public:
    /// The built-in default case.
    static Simulation default_case() {
        AcdepSim* sim = nullptr;
        detail::check(acdep_sim_create_default(&sim));
        return Simulation(sim);
    }

    /// A case from TOML text.
    static Simulation from_toml(const std::string& toml) {
        AcdepSim* sim = nullptr;
        detail::check(acdep_sim_create_from_toml(toml.c_str(), &sim));
        return Simulation(sim);
    }

    /// A case from a TOML file.
    static Simulation from_file(const std::string& path) {
        AcdepSim* sim = nullptr;
        detail::check(acdep_sim_create_from_file(path.c_str(), &sim));
        return Simulation(sim);
    }

    /// A case built in code.
    static Simulation from_config(const Config& config) {
        const AcdepConfig c = config.to_c();
        AcdepSim* sim = nullptr;
        detail::check(acdep_sim_create_from_config(&c, &sim));
        return Simulation(sim);
    }

    /// Takes ownership of a handle from the C API (NULL gives an empty object).
    explicit Simulation(AcdepSim* handle) noexcept : handle_(handle) {}

    Simulation(const Simulation& other) : handle_(nullptr) {
        detail::check(acdep_sim_clone(other.handle_, &handle_), other.handle_);
    }
    Simulation(Simulation&& other) noexcept : handle_(std::exchange(other.handle_, nullptr)) {}
    Simulation& operator=(const Simulation& other) {
        if (this != &other) {
            Simulation copy(other);
            std::swap(handle_, copy.handle_);
        }
        return *this;
    }
    Simulation& operator=(Simulation&& other) noexcept {
        if (this != &other) {
            acdep_sim_free(handle_);
            handle_ = std::exchange(other.handle_, nullptr);
        }
        return *this;
    }
    ~Simulation() { acdep_sim_free(handle_); }

    /// Changes the field from the next step on (amplitude >= 0 V/m, frequency > 0 Hz).
    void set_field(double amplitude, double frequency) {
        detail::check(acdep_sim_set_field(handle_, amplitude, frequency), handle_);
    }

    /// The applied field.
    Field field() const {
        Field f{0.0, 0.0};
        detail::check(acdep_sim_get_field(handle_, &f.amplitude, &f.frequency), handle_);
        return f;
    }

    /// One adaptive internal step.
    StepReport step() {
        StepReport report{};
        detail::check(acdep_sim_step(handle_, &report), handle_);
        return report;
    }

    /// Advances to exactly t_end (s).
    void advance_to(double t_end) { detail::check(acdep_sim_advance_to(handle_, t_end), handle_); }

    /// Simulated time (s).
    double time() const {
        double t = 0.0;
        detail::check(acdep_sim_time(handle_, &t), handle_);
        return t;
    }

    /// Internal steps taken since the start.
    std::uint64_t steps_taken() const {
        std::uint64_t n = 0;
        detail::check(acdep_sim_steps_taken(handle_, &n), handle_);
        return n;
    }

    /// Number of particles.
    std::size_t particle_count() const {
        std::size_t n = 0;
        detail::check(acdep_sim_particle_count(handle_, &n), handle_);
        return n;
    }

    /// Particle states and DEP loads (SI) into `out`, resized to fit (reuses its storage).
    void particles(std::vector<Particle>& out) const {
        out.resize(particle_count());
        detail::check(acdep_sim_get_particles(handle_, out.data(), out.size()), handle_);
    }

    /// Particle states and DEP loads (SI).
    std::vector<Particle> particles() const {
        std::vector<Particle> out;
        particles(out);
        return out;
    }

    /// Angle (degrees, 0 to 90) between the pair's line of centres and the field.
    double pair_angle() const {
        double degrees = 0.0;
        detail::check(acdep_sim_pair_angle(handle_, &degrees), handle_);
        return degrees;
    }

    /// The evolving state as a blob for restore_state.
    std::vector<std::uint8_t> save_state() const {
        std::size_t size = 0;
        detail::check(acdep_sim_save_state(handle_, nullptr, 0, &size), handle_);
        std::vector<std::uint8_t> blob(size);
        detail::check(acdep_sim_save_state(handle_, blob.data(), blob.size(), &size), handle_);
        blob.resize(size);
        return blob;
    }

    /// Restores a blob from save_state of a simulation of the same case.
    void restore_state(const std::uint8_t* data, std::size_t size) {
        detail::check(acdep_sim_restore_state(handle_, data, size), handle_);
    }
    void restore_state(const std::vector<std::uint8_t>& blob) {
        restore_state(blob.data(), blob.size());
    }

    /// The C handle (still owned by this object).
    AcdepSim* get() const noexcept { return handle_; }

    /// Gives up ownership of the C handle (the caller frees it with acdep_sim_free).
    AcdepSim* release() noexcept { return std::exchange(handle_, nullptr); }

    /// True when this object owns a handle.
    explicit operator bool() const noexcept { return handle_ != nullptr; }

private:
    AcdepSim* handle_;
};

}  // namespace acdep

#endif  // ACDEP_HPP
