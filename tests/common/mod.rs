//! Helpers shared by the dynamics integration tests.

use acdep::Simulation;

/// Time (s) for the pair angle to go from its start to within 5 degrees of 90 (the final angle
/// of an unlike pair), interpolated linearly between the two steps around the crossing.
pub fn time_to_alignment_of(mut sim: Simulation) -> f64 {
    let mut prev = (sim.time(), sim.pair_angle_degrees().unwrap());
    loop {
        sim.step().unwrap();
        let a = sim.pair_angle_degrees().unwrap();
        if a >= 85.0 {
            return prev.0 + (85.0 - prev.1) / (a - prev.1) * (sim.time() - prev.0);
        }
        prev = (sim.time(), a);
        assert!(sim.time() < 1.0, "no alignment within 1 s");
    }
}
