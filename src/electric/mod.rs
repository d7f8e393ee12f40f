//! The electric problem: sharp-interface finite-volume solve of the complex potential and the
//! time-averaged Maxwell-stress DEP force and torque.

pub mod materials;
