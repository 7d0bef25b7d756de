//! Plane geometry of the monolayer: the periodic cell as a torus in fractional coordinates, one
//! cell list, and the pair searches built on it.
//!
//! Every neighbour search of the crate goes through [`cell_list::CellList`]: the seeding (RSA
//! overlap tests, the compression's Verlet list, the overlap check [`pairs::pairs_within`]), the
//! bond-order analysis ([`crate::structure`]), the lubrication pair list
//! ([`crate::lubrication::near_pairs`]), the real-space Verlet list of the fast far field
//! ([`crate::farfield::fast`]) and [`crate::system::close_pairs`]. Positions are handled in the
//! fractional coordinates `s = B⁻¹x ∈ [0, 1)²` of the Gauss–Lagrange reduced basis `B`
//! ([`crate::lattice::Lattice::reduced`]), so sheared and strained cells, and cells smaller than
//! the search radius (several images of one pair, a sphere near its own image), are handled
//! exactly; free space uses the same list over the bounding box, without wrapping.
//!
//! Lengths are whatever unit the caller's positions and lattice share (sphere radii inside the
//! library). Cell lists: Allen & Tildesley, *Computer Simulation of Liquids* (1987), §5.3.2;
//! lattice reduction: Nguyen & Stehlé (2009), ACM Trans. Algorithms 5, 46 (the 2D Gauss–Lagrange
//! algorithm).

pub mod cell_list;
pub mod pairs;
pub mod verlet;

pub use cell_list::{CellList, Insertion, Torus};
pub use pairs::{free_space_pairs, pairs_within, periodic_image_pairs};
