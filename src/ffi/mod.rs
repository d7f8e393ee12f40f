//! The C ABI (`acdep_*` functions, header `include/acdep.h`). Thin adapter over
//! [`crate::coupling::Simulation`]: no physics here.
