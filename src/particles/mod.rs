//! Particle state and short-range contact forces.
