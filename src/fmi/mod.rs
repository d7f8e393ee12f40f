//! FMI 2.0 and FMI 3.0 co-simulation interfaces over [`crate::coupling::Simulation`]: no physics here.
