//! Particle-mesh evaluation of the wave-space far field on a 2D periodic mesh (theory.md §4).
//!
//! * `window` (crate-private): the ES ("exponential of semicircle") window of FINUFFT (Barnett, Magland &
//!   af Klinteberg 2019) and its Fourier transform, used for spreading and interpolation;
//! * [`q2d`]: the quasi-2D kernel `Ĝ₂D(k)` assembled from the tabulated radial functions
//!   `A0`, `A1` of theory.md §3;
//! * `spectral` (crate-private): spread → FFT → kernel → inverse FFT → interpolate, in the fractional
//!   coordinates of the lattice (Lindbo & Tornberg 2011 spectral Ewald; Fiore et al. 2017 PSE).
//!
//! The radial functions are tabulated with [`crate::chebyshev::ChebTable`].
//!
//! Units: sphere radius `a = 1`, viscosity `μ = 1`, as everywhere inside the library.

//! Only [`q2d`] is public (the quasi-2D kernel is checked against direct quadrature from the
//! outside, tests/fast_farfield.rs); the window and the spread–FFT–interpolate machinery are
//! crate-private and reached through [`crate::farfield::fast::FastFarField`].

pub mod q2d;
pub(crate) mod spectral;
pub(crate) mod window;
