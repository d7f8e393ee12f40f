//! Random call sequences over the public `extern "C"` functions (issue 5, item 4): NULL handles and
//! outputs, garbage and mutated TOML, absurd sizes and counts, NaN/infinite/negative numbers,
//! corrupt, truncated and foreign state blobs, use after clone, free at any point.
//!
//! Checked on every call: the process does not crash (a panic escaping an `extern "C"` function
//! aborts it, failing the test), no call reports `ACDEP_STATUS_INTERNAL` (a caught panic), every
//! status is a defined value, every failure leaves a message naming the function, a failed
//! constructor leaves `*out == NULL`, and every value read back from a live handle is finite.
//!
//! `PROPTEST_CASES` sets the number of sequences (default 256, each of 1 to 48 calls); the test
//! prints how many cases and calls ran and the statuses seen (`cargo test -- --nocapture`).
//! The seed is fixed (the same sequences every run); `ACDEP_PROPTEST_RANDOM=1` draws new ones.

use acdep::ffi::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use std::collections::BTreeMap;
use std::ffi::{c_char, CStr, CString};
use std::ptr::{null, null_mut};

const DIPOLE_TOML: &str = include_str!("abi/dipole_pair.toml");
const DIPOLE_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/abi/dipole_pair.toml");

/// A number that is often pathological: NaN, infinities, signed zeros, the extremes of `f64`
/// (amplitude `f64::MAX` would overflow `E0^2`, frequency `f64::MIN_POSITIVE` would overflow
/// `sigma/omega`: the kernel's validation must reject both with a status), and ordinary values.
fn number() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        Just(-1.0),
        Just(0.0),
        Just(-0.0),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE),
        Just(5e4),
        Just(1e5),
        Just(1e7),
        -1e9..1e9f64,
        any::<f64>(),
    ]
}

/// A size or count that is often absurd.
fn size() -> impl Strategy<Value = usize> {
    prop_oneof![
        Just(0usize),
        Just(1),
        Just(usize::MAX),
        Just(isize::MAX as usize + 1),
        Just(ACDEP_MAX_PARTICLES + 1),
        0usize..4096,
    ]
}

#[derive(Debug, Clone)]
enum Text {
    Null,
    Valid,
    /// The valid case with a byte range replaced by arbitrary bytes.
    Mutated(usize, usize, Vec<u8>),
    /// Arbitrary bytes (cut at the first NUL).
    Garbage(Vec<u8>),
    /// The valid case with one number replaced.
    Number(f64),
}

fn text() -> impl Strategy<Value = Text> {
    prop_oneof![
        1 => Just(Text::Null),
        3 => Just(Text::Valid),
        1 => (0usize..800, 0usize..40, proptest::collection::vec(any::<u8>(), 0..24))
            .prop_map(|(at, len, bytes)| Text::Mutated(at, len, bytes)),
        1 => proptest::collection::vec(any::<u8>(), 0..200).prop_map(Text::Garbage),
        1 => number().prop_map(Text::Number),
    ]
}

impl Text {
    fn to_c(&self) -> Option<CString> {
        let bytes: Vec<u8> = match self {
            Text::Null => return None,
            Text::Valid => DIPOLE_TOML.as_bytes().to_vec(),
            Text::Mutated(at, len, with) => {
                let mut b = DIPOLE_TOML.as_bytes().to_vec();
                let at = (*at).min(b.len());
                let end = (at + len).min(b.len());
                b.splice(at..end, with.iter().copied());
                b
            }
            Text::Garbage(b) => b.clone(),
            Text::Number(x) => DIPOLE_TOML
                .replacen("5e4", &format!("{x:e}"), 1)
                .into_bytes(),
        };
        let cut: Vec<u8> = bytes.into_iter().take_while(|&b| b != 0).collect();
        Some(CString::new(cut).unwrap())
    }
}

#[derive(Debug, Clone)]
struct ConfigArgs {
    size: Option<usize>,
    version: u32,
    fidelity: i32,
    values: [f64; 7],
    grid: (u32, u32),
    particles: Vec<[f64; 6]>,
    /// Particle count: the array length, or an absurd value (above the limit), or with NULL.
    count: Count,
}

#[derive(Debug, Clone)]
enum Count {
    Exact,
    Fewer,
    Absurd(usize),
    NullArray(usize),
}

fn config_args() -> impl Strategy<Value = ConfigArgs> {
    let particle = prop_oneof![
        Just([-5.3e-6, -5.3e-6, 5e-6, 2.55, 1e-2, 0.0]),
        Just([5.3e-6, 5.3e-6, 5e-6, 2.55, 2e-4, 0.0]),
        [number(), number(), number(), number(), number(), number()],
    ];
    (
        prop_oneof![3 => Just(None), 1 => size().prop_map(Some)],
        prop_oneof![4 => Just(ACDEP_CONFIG_VERSION), 1 => any::<u32>()],
        prop_oneof![Just(0), Just(1), any::<i32>()],
        prop_oneof![
            Just([100e-6, 100e-6, 8.0, 78.0, 1e-3, 1e-3, 5e4]),
            [
                number(),
                number(),
                number(),
                number(),
                number(),
                number(),
                number()
            ],
        ],
        prop_oneof![
            3 => Just((0u32, 0u32)),
            1 => (any::<u32>(), any::<u32>()),
            1 => (0u32..300, 0u32..300)
        ],
        proptest::collection::vec(particle, 0..4),
        prop_oneof![
            3 => Just(Count::Exact),
            1 => Just(Count::Fewer),
            1 => (ACDEP_MAX_PARTICLES + 1..=usize::MAX).prop_map(Count::Absurd),
            1 => size().prop_map(Count::NullArray),
        ],
    )
        .prop_map(
            |(size, version, fidelity, values, grid, particles, count)| ConfigArgs {
                size,
                version,
                fidelity,
                values,
                grid,
                particles,
                count,
            },
        )
}

#[derive(Debug, Clone)]
enum Blob {
    Null,
    /// The last saved blob (of whatever handle), unchanged.
    Saved,
    /// The last saved blob, truncated to this fraction.
    Truncated(f64),
    /// The last saved blob with one byte flipped.
    Flipped(usize, u8),
    Random(Vec<u8>),
}

#[derive(Debug, Clone)]
enum Op {
    CreateDefaultNull,
    CreateToml(Text, bool),
    CreateFile(u8, bool),
    CreateConfig(ConfigArgs, bool),
    ConfigInit(usize, bool),
    Free(usize),
    Clone(usize, bool),
    SetField(usize, f64, f64),
    Step(usize, bool),
    AdvanceBy(usize, f64),
    AdvanceToAbsolute(usize, f64),
    Query(usize, u8, bool),
    GetParticles(usize, usize, bool),
    Save(usize, usize, u8),
    Restore(usize, Blob),
    StatusName(i32),
}

fn op() -> impl Strategy<Value = Op> {
    let slot = 0usize..3; // index into the live handles; past the end means NULL
    prop_oneof![
        1 => Just(Op::CreateDefaultNull),
        4 => (text(), any::<bool>()).prop_map(|(t, n)| Op::CreateToml(t, n)),
        1 => (0u8..4, any::<bool>()).prop_map(|(k, n)| Op::CreateFile(k, n)),
        3 => (config_args(), any::<bool>()).prop_map(|(c, n)| Op::CreateConfig(c, n)),
        1 => (size(), any::<bool>()).prop_map(|(s, n)| Op::ConfigInit(s, n)),
        1 => slot.clone().prop_map(Op::Free),
        1 => (slot.clone(), any::<bool>()).prop_map(|(s, n)| Op::Clone(s, n)),
        3 => (slot.clone(), number(), number()).prop_map(|(s, a, f)| Op::SetField(s, a, f)),
        4 => (slot.clone(), any::<bool>()).prop_map(|(s, r)| Op::Step(s, r)),
        2 => (slot.clone(), 0.0..4.0f64).prop_map(|(s, k)| Op::AdvanceBy(s, k)),
        1 => (slot.clone(), number()).prop_map(|(s, t)| Op::AdvanceToAbsolute(s, t)),
        3 => (slot.clone(), 0u8..5, any::<bool>()).prop_map(|(s, q, n)| Op::Query(s, q, n)),
        2 => (slot.clone(), 0usize..5, any::<bool>()).prop_map(|(s, c, n)| Op::GetParticles(s, c, n)),
        3 => (slot.clone(), size(), 0u8..4).prop_map(|(s, c, m)| Op::Save(s, c, m)),
        3 => (
            slot.clone(),
            prop_oneof![
                1 => Just(Blob::Null),
                2 => Just(Blob::Saved),
                1 => (0.0..1.0f64).prop_map(Blob::Truncated),
                1 => (any::<usize>(), 1u8..=255).prop_map(|(i, x)| Blob::Flipped(i, x)),
                1 => proptest::collection::vec(any::<u8>(), 0..128).prop_map(Blob::Random),
            ]
        )
            .prop_map(|(s, b)| Op::Restore(s, b)),
        1 => any::<i32>().prop_map(Op::StatusName),
    ]
}

/// Tallies across all cases.
#[derive(Default)]
struct Tally {
    cases: usize,
    calls: usize,
    statuses: BTreeMap<&'static str, usize>,
}

struct Harness<'a> {
    live: Vec<*mut AcdepSim>,
    last_blob: Vec<u8>,
    tally: &'a mut Tally,
}

fn message() -> String {
    // SAFETY: acdep_last_error returns a valid NUL-terminated string.
    unsafe { CStr::from_ptr(acdep_last_error()) }
        .to_string_lossy()
        .into_owned()
}

fn status_name(s: i32) -> &'static str {
    // SAFETY: a static NUL-terminated string.
    let name = unsafe { CStr::from_ptr(acdep_status_name(s)) };
    AcdepStatus::ALL
        .iter()
        .map(|x| x.name())
        .find(|n| *n == name.to_str().unwrap())
        .unwrap_or("ACDEP_STATUS_UNKNOWN")
}

impl Harness<'_> {
    fn handle(&self, slot: usize) -> *mut AcdepSim {
        self.live.get(slot).copied().unwrap_or(null_mut())
    }

    /// Checks a returned status; `Err` describes a violated property.
    fn check(&mut self, function: &str, status: AcdepStatus) -> Result<bool, TestCaseError> {
        self.tally.calls += 1;
        let code = status as i32;
        prop_assert!(
            (0..=9).contains(&code),
            "{function}: undefined status {code}"
        );
        *self.tally.statuses.entry(status.name()).or_default() += 1;
        prop_assert_ne!(
            status,
            AcdepStatus::Internal,
            "{}: a panic was caught: {}",
            function,
            message()
        );
        if status != AcdepStatus::Ok {
            let m = message();
            prop_assert!(m.starts_with(function), "{function}: message `{m}`");
        }
        Ok(status == AcdepStatus::Ok)
    }

    fn adopt(
        &mut self,
        function: &str,
        status: AcdepStatus,
        out: *mut AcdepSim,
    ) -> Result<(), TestCaseError> {
        if self.check(function, status)? {
            prop_assert!(!out.is_null());
            self.live.push(out);
        } else {
            prop_assert!(out.is_null(), "{function}: *out not NULL after failure");
        }
        Ok(())
    }

    /// Every value readable from a live handle is finite.
    fn check_readouts(&mut self, sim: *mut AcdepSim) -> Result<(), TestCaseError> {
        let (mut t, mut n, mut a, mut f) = (f64::NAN, usize::MAX, f64::NAN, f64::NAN);
        // SAFETY: `sim` is live; the outputs are valid locals.
        unsafe {
            prop_assert_eq!(acdep_sim_time(sim, &mut t), AcdepStatus::Ok);
            prop_assert_eq!(acdep_sim_particle_count(sim, &mut n), AcdepStatus::Ok);
            prop_assert_eq!(acdep_sim_get_field(sim, &mut a, &mut f), AcdepStatus::Ok);
            let mut p = vec![AcdepParticle::default(); n];
            prop_assert_eq!(
                acdep_sim_get_particles(sim, p.as_mut_ptr(), n),
                AcdepStatus::Ok
            );
            prop_assert!(t.is_finite() && t >= 0.0 && a.is_finite() && a >= 0.0 && f > 0.0);
            for q in &p {
                let v = [
                    q.x, q.y, q.angle, q.u, q.v, q.omega, q.force_x, q.force_y, q.torque, q.cm_re,
                    q.cm_im,
                ];
                prop_assert!(
                    v.iter().all(|x| x.is_finite()),
                    "non-finite read-out {:?}",
                    q
                );
            }
        }
        Ok(())
    }

    fn run(&mut self, op: &Op) -> Result<(), TestCaseError> {
        // SAFETY (whole match): every handle passed is NULL or live (freed ones leave `live`),
        // every output pointer is NULL or a valid local, every buffer's length is what is passed
        // (absurd sizes are passed only with NULL or are refused before any access, as documented).
        unsafe {
            match op {
                Op::CreateDefaultNull => {
                    let s = acdep_sim_create_default(null_mut());
                    self.check("acdep_sim_create_default", s)?;
                    prop_assert_eq!(s, AcdepStatus::NullPointer);
                }
                Op::CreateToml(text, null_out) => {
                    let c = text.to_c();
                    let ptr: *const c_char = c.as_ref().map_or(null(), |c| c.as_ptr());
                    let mut out = null_mut();
                    let out_ptr = if *null_out {
                        null_mut()
                    } else {
                        &mut out as *mut _
                    };
                    let s = acdep_sim_create_from_toml(ptr, out_ptr);
                    self.adopt("acdep_sim_create_from_toml", s, out)?;
                    if matches!(text, Text::Valid) && !*null_out {
                        prop_assert_eq!(s, AcdepStatus::Ok);
                    }
                }
                Op::CreateFile(kind, null_out) => {
                    let path = match kind {
                        0 => Some(CString::new(DIPOLE_PATH).unwrap()),
                        1 => Some(CString::new("/nonexistent/acdep.toml").unwrap()),
                        2 => Some(CString::new(env!("CARGO_MANIFEST_DIR")).unwrap()),
                        _ => None,
                    };
                    let ptr = path.as_ref().map_or(null(), |c| c.as_ptr());
                    let mut out = null_mut();
                    let out_ptr = if *null_out {
                        null_mut()
                    } else {
                        &mut out as *mut _
                    };
                    let s = acdep_sim_create_from_file(ptr, out_ptr);
                    self.adopt("acdep_sim_create_from_file", s, out)?;
                }
                Op::CreateConfig(args, null_out) => {
                    let mut c = std::mem::MaybeUninit::<AcdepConfig>::uninit();
                    prop_assert_eq!(
                        acdep_config_init(c.as_mut_ptr(), std::mem::size_of::<AcdepConfig>()),
                        AcdepStatus::Ok
                    );
                    let mut c = c.assume_init();
                    let specs: Vec<AcdepParticleSpec> = args
                        .particles
                        .iter()
                        .map(|p| AcdepParticleSpec {
                            x: p[0],
                            y: p[1],
                            radius: p[2],
                            relative_permittivity: p[3],
                            conductivity: p[4],
                            angle: p[5],
                        })
                        .collect();
                    if let Some(size) = args.size {
                        c.size = size;
                    }
                    c.version = args.version;
                    c.fidelity = args.fidelity;
                    let v = args.values;
                    c.domain.width = v[0];
                    c.domain.height = v[1];
                    c.domain.cells_per_radius = v[2];
                    (c.domain.nx, c.domain.ny) = args.grid;
                    c.fluid.relative_permittivity = v[3];
                    c.fluid.conductivity = v[4];
                    c.fluid.viscosity = v[5];
                    c.field.amplitude = v[6];
                    (c.particles, c.particle_count) = match args.count {
                        Count::Exact => (specs.as_ptr(), specs.len()),
                        Count::Fewer => (specs.as_ptr(), specs.len().saturating_sub(1)),
                        Count::Absurd(n) => (specs.as_ptr(), n),
                        Count::NullArray(n) => (null(), n),
                    };
                    let mut out = null_mut();
                    let out_ptr = if *null_out {
                        null_mut()
                    } else {
                        &mut out as *mut _
                    };
                    let s = acdep_sim_create_from_config(&c, out_ptr);
                    self.adopt("acdep_sim_create_from_config", s, out)?;
                }
                Op::ConfigInit(size, null_config) => {
                    let mut c = std::mem::MaybeUninit::<AcdepConfig>::uninit();
                    let ptr = if *null_config {
                        null_mut()
                    } else {
                        c.as_mut_ptr()
                    };
                    // An absurd size is refused before anything is written.
                    let s = acdep_config_init(ptr, *size);
                    self.check("acdep_config_init", s)?;
                    let ok = !*null_config && *size == std::mem::size_of::<AcdepConfig>();
                    prop_assert_eq!(s == AcdepStatus::Ok, ok);
                }
                Op::Free(slot) => {
                    let sim = self.handle(*slot);
                    acdep_sim_free(sim);
                    if *slot < self.live.len() {
                        self.live.remove(*slot);
                    }
                }
                Op::Clone(slot, null_out) => {
                    let sim = self.handle(*slot);
                    let mut out = null_mut();
                    let out_ptr = if *null_out {
                        null_mut()
                    } else {
                        &mut out as *mut _
                    };
                    let s = acdep_sim_clone(sim, out_ptr);
                    self.adopt("acdep_sim_clone", s, out)?;
                }
                Op::SetField(slot, a, f) => {
                    let sim = self.handle(*slot);
                    let s = acdep_sim_set_field(sim, *a, *f);
                    self.check("acdep_sim_set_field", s)?;
                    if !sim.is_null() {
                        let valid = a.is_finite() && *a >= 0.0 && f.is_finite() && *f > 0.0;
                        if !valid {
                            prop_assert_eq!(s, AcdepStatus::InvalidArgument);
                        }
                    }
                }
                Op::Step(slot, with_report) => {
                    let sim = self.handle(*slot);
                    let mut r = AcdepStepReport::default();
                    let rp = if *with_report {
                        &mut r as *mut _
                    } else {
                        null_mut()
                    };
                    let s = acdep_sim_step(sim, rp);
                    if self.check("acdep_sim_step", s)? && *with_report {
                        prop_assert!(r.dt > 0.0 && r.dt.is_finite(), "dt {}", r.dt);
                    }
                }
                Op::AdvanceBy(slot, multiple) => {
                    // One step, then advance by up to 4 of its step sizes: the work stays bounded
                    // whatever the field (a huge amplitude makes the time scale tiny).
                    let sim = self.handle(*slot);
                    let mut r = AcdepStepReport::default();
                    let s = acdep_sim_step(sim, &mut r);
                    if self.check("acdep_sim_step", s)? {
                        let mut t = f64::NAN;
                        prop_assert_eq!(acdep_sim_time(sim, &mut t), AcdepStatus::Ok);
                        let target = t + multiple * r.dt;
                        let s = acdep_sim_advance_to(sim, target);
                        if self.check("acdep_sim_advance_to", s)? {
                            let mut now = f64::NAN;
                            acdep_sim_time(sim, &mut now);
                            prop_assert_eq!(now, target);
                        }
                    }
                }
                Op::AdvanceToAbsolute(slot, t_end) => {
                    // Only targets that are invalid or cheap: the past, NaN, infinities, now.
                    let sim = self.handle(*slot);
                    let mut t = 0.0;
                    if !sim.is_null() {
                        acdep_sim_time(sim, &mut t);
                    }
                    let target = if t_end.is_finite() && *t_end > t {
                        t
                    } else {
                        *t_end
                    };
                    let s = acdep_sim_advance_to(sim, target);
                    self.check("acdep_sim_advance_to", s)?;
                }
                Op::Query(slot, which, null_out) => {
                    let sim = self.handle(*slot);
                    let (mut x, mut y, mut n, mut k) = (0.0f64, 0.0f64, 0usize, 0u64);
                    let (name, s) = match (which, null_out) {
                        (0, false) => ("acdep_sim_time", acdep_sim_time(sim, &mut x)),
                        (0, true) => ("acdep_sim_time", acdep_sim_time(sim, null_mut())),
                        (1, false) => ("acdep_sim_steps_taken", acdep_sim_steps_taken(sim, &mut k)),
                        (1, true) => (
                            "acdep_sim_steps_taken",
                            acdep_sim_steps_taken(sim, null_mut()),
                        ),
                        (2, false) => (
                            "acdep_sim_particle_count",
                            acdep_sim_particle_count(sim, &mut n),
                        ),
                        (2, true) => (
                            "acdep_sim_particle_count",
                            acdep_sim_particle_count(sim, null_mut()),
                        ),
                        (3, false) => (
                            "acdep_sim_get_field",
                            acdep_sim_get_field(sim, &mut x, &mut y),
                        ),
                        (3, true) => (
                            "acdep_sim_get_field",
                            acdep_sim_get_field(sim, &mut x, null_mut()),
                        ),
                        (_, false) => ("acdep_sim_pair_angle", acdep_sim_pair_angle(sim, &mut x)),
                        (_, true) => (
                            "acdep_sim_pair_angle",
                            acdep_sim_pair_angle(sim, null_mut()),
                        ),
                    };
                    if self.check(name, s)? {
                        prop_assert!(x.is_finite() && y.is_finite());
                    } else {
                        // The handle's own message too.
                        let m = CStr::from_ptr(acdep_sim_last_error(sim))
                            .to_string_lossy()
                            .into_owned();
                        prop_assert!(m.starts_with(name), "handle message `{m}`");
                    }
                }
                Op::GetParticles(slot, capacity, null_out) => {
                    let sim = self.handle(*slot);
                    let mut p = vec![AcdepParticle::default(); *capacity];
                    let ptr = if *null_out {
                        null_mut()
                    } else {
                        p.as_mut_ptr()
                    };
                    let s = acdep_sim_get_particles(sim, ptr, *capacity);
                    self.check("acdep_sim_get_particles", s)?;
                }
                Op::Save(slot, capacity, mode) => {
                    let sim = self.handle(*slot);
                    let mut size = 0usize;
                    let s = match mode {
                        // Size query, then the exact buffer.
                        0 => {
                            let s = acdep_sim_save_state(sim, null_mut(), 0, &mut size);
                            if self.check("acdep_sim_save_state", s)? {
                                let mut blob = vec![0u8; size];
                                let s =
                                    acdep_sim_save_state(sim, blob.as_mut_ptr(), size, &mut size);
                                prop_assert_eq!(s, AcdepStatus::Ok);
                                self.last_blob = blob;
                            }
                            s
                        }
                        // A real buffer of arbitrary (bounded) capacity.
                        1 => {
                            let cap = (*capacity).min(1 << 16);
                            let mut blob = vec![0u8; cap];
                            acdep_sim_save_state(sim, blob.as_mut_ptr(), cap, &mut size)
                        }
                        // NULL buffer with an absurd capacity.
                        2 => acdep_sim_save_state(sim, null_mut(), (*capacity).max(1), &mut size),
                        _ => acdep_sim_save_state(sim, null_mut(), 0, null_mut()),
                    };
                    self.check("acdep_sim_save_state", s)?;
                }
                Op::Restore(slot, blob) => {
                    let sim = self.handle(*slot);
                    let bytes: Option<Vec<u8>> = match blob {
                        Blob::Null => None,
                        Blob::Saved => Some(self.last_blob.clone()),
                        Blob::Truncated(f) => {
                            let n = (self.last_blob.len() as f64 * f) as usize;
                            Some(self.last_blob[..n].to_vec())
                        }
                        Blob::Flipped(i, x) => {
                            let mut b = self.last_blob.clone();
                            if !b.is_empty() {
                                let i = i % b.len();
                                b[i] ^= x;
                            }
                            Some(b)
                        }
                        Blob::Random(b) => Some(b.clone()),
                    };
                    let s = match &bytes {
                        None => acdep_sim_restore_state(sim, null(), 0),
                        Some(b) => acdep_sim_restore_state(sim, b.as_ptr(), b.len()),
                    };
                    self.check("acdep_sim_restore_state", s)?;
                    if !sim.is_null() && bytes.is_some() && s != AcdepStatus::Ok {
                        prop_assert_eq!(s, AcdepStatus::InvalidState);
                    }
                }
                Op::StatusName(v) => {
                    let name = status_name(*v);
                    prop_assert_eq!(name == "ACDEP_STATUS_UNKNOWN", !(0..=9).contains(v));
                }
            }
        }
        for i in 0..self.live.len() {
            let sim = self.live[i];
            self.check_readouts(sim)?;
        }
        Ok(())
    }
}

#[test]
fn random_call_sequences_never_crash_and_always_report() {
    let cases: u32 = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(256);
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    // A fixed seed by default, so that CI runs the same sequences every time (deterministic);
    // ACDEP_PROPTEST_RANDOM=1 explores new ones.
    let mut runner = if std::env::var_os("ACDEP_PROPTEST_RANDOM").is_some() {
        TestRunner::new(config)
    } else {
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha))
    };
    let tally = std::cell::RefCell::new(Tally::default());
    let strategy = proptest::collection::vec(op(), 1..48);
    let result = runner.run(&strategy, |ops| {
        let mut tally = tally.borrow_mut();
        let mut harness = Harness {
            live: Vec::new(),
            last_blob: Vec::new(),
            tally: &mut tally,
        };
        harness.tally.cases += 1;
        // Every sequence starts with one live handle of the dipole case.
        let start = CString::new(DIPOLE_TOML).unwrap();
        let mut first = null_mut();
        // SAFETY: a valid string and output pointer.
        let status = unsafe { acdep_sim_create_from_toml(start.as_ptr(), &mut first) };
        harness.adopt("acdep_sim_create_from_toml", status, first)?;
        let outcome = ops.iter().try_for_each(|op| harness.run(op));
        for sim in harness.live.drain(..) {
            // SAFETY: every live handle is freed exactly once.
            unsafe { acdep_sim_free(sim) };
        }
        outcome
    });
    let tally = tally.into_inner();
    println!(
        "ffi proptest: {} cases (including shrinking), {} calls; statuses: {:?}",
        tally.cases, tally.calls, tally.statuses
    );
    if let Err(e) = result {
        panic!("{e}");
    }
    // Not vacuous: the sequences reached both successes and a range of failures.
    for status in [
        "ACDEP_STATUS_OK",
        "ACDEP_STATUS_NULL_POINTER",
        "ACDEP_STATUS_INVALID_ARGUMENT",
        "ACDEP_STATUS_INVALID_CONFIG",
        "ACDEP_STATUS_IO",
        "ACDEP_STATUS_BUFFER_TOO_SMALL",
        "ACDEP_STATUS_INVALID_STATE",
        "ACDEP_STATUS_UNSUPPORTED_VERSION",
    ] {
        assert!(
            tally.statuses.get(status).copied().unwrap_or(0) > 0,
            "no call returned {status}: the generators do not reach it"
        );
    }
    assert!(tally.cases >= cases as usize);
}
