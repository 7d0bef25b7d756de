//! Structure analysis of a monolayer, lengths in sphere radii (`a = 1`), periodic cells in any
//! (sheared, strained) basis; every pair search goes through the shared cell list of
//! [`crate::geometry`].
//!
//! * [`orientational`] — six-fold bond-orientational order (Nelson & Halperin 1979, PRB 19,
//!   2457; Steinhardt, Nelson & Ronchetti 1983, PRB 28, 784), the measure that tells an
//!   amorphous packing from a crystal (ψ₆ = 1 for a hexagonal lattice, 0 for a square one);
//! * [`pair_distribution`] — the anisotropic pair distribution `g(r, θ)` in the lab frame and
//!   its angular average `g(r)`;
//! * [`contacts`] — the number of contacts (or near contacts) of each particle.

pub mod contacts;
pub mod orientational;
pub mod pair_distribution;

pub use contacts::{contact_number_histogram, contact_numbers, CONTACT_GAP_TOLERANCE, NEAR_CONTACT_GAP};
pub use orientational::{
    bond_order, bond_order_with_cutoff, default_bond_cutoff, local_bond_order, BondOrder, LocalOrder,
};
pub use pair_distribution::{FrameCounts, PairBins, PairDistribution};
