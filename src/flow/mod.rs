//! Stokes flow on the staggered grid with a direct-forcing immersed-boundary method, and the grand
//! resistance matrix of the particles.
