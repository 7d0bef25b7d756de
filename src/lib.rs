//! # monolayer-sd
//!
//! Stokesian Dynamics for a monolayer of identical rigid spheres (centres in the plane `z = 0`,
//! fluid unbounded above and below), free or doubly periodic in the plane, under any
//! two-dimensional linear flow.
//!
//! Data flows one way: [`scene`] parses and validates a scene file into a [`system::Suspension`]
//! and typed settings; [`solver`] builds the hydrodynamic operators ([`farfield`],
//! [`lubrication`]) and solves; [`dynamics`] steps the particles; [`run`] drives a run and hands
//! each sample to the writers of [`output`]. Inside the numerical modules lengths are in units of
//! the sphere radius `a` and the viscosity is `μ = 1`; physical units are restored at the
//! solver's boundary. The command line (`src/cli/`) is a separate binary built on this library.
//! See `docs/architecture.md`.
//!
//! ```
//! use monolayer_sd::prelude::*;
//!
//! // one sphere in simple shear: a free sphere rotates with the fluid and has S = (20/3)πμa³E
//! let shear = LinearFlow::new([[0.0, 1.0], [0.0, 0.0]])?;
//! let one = Suspension::new(1.0, 1.0, vec![[0.0, 0.0]], vec![], vec![], Domain::Unbounded, shear, HydrodynamicLevel::FTS)?;
//! let sol = HydrodynamicSettings::default().build().solve(&one)?;
//! assert!((sol.angular_velocities[0] + 0.5).abs() < 1e-12);
//! let s_xy = 20.0 / 3.0 * std::f64::consts::PI * 0.5;
//! assert!((sol.stresslets[0].xy - s_xy).abs() < 1e-10 * s_xy);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod brownian;
pub mod chebyshev;
pub mod contact;
pub(crate) mod cpu;
pub mod dynamics;
pub mod error;
pub mod farfield;
pub mod flow;
pub mod geometry;
pub mod lattice;
pub mod lubrication;
pub mod mesh;
pub mod output;
pub mod prelude;
pub(crate) mod quadrature;
pub mod rheology;
pub mod run;
pub mod scene;
pub mod screening;
pub mod sector;
pub mod seeding;
pub mod solver;
pub(crate) mod special;
pub mod structure;
pub mod study;
pub mod system;
pub mod twobody;
pub mod vec2;
