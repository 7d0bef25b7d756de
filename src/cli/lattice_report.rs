//! `monolayer-sd lattice`: a text report of the reproducing periodic cell of a flow.

use monolayer_sd::error::InputError;
use monolayer_sd::flow::{FlowClass, LinearFlow};
use monolayer_sd::lattice::reproducing::{flow_rate_scale, IntMat, ReproducingLattice, AUTO_MAX_TRACE};
use monolayer_sd::vec2::{cross, dot, norm};
use std::f64::consts::PI;
use std::fmt::Write;

fn int_det(m: IntMat) -> i64 {
    m[0][0] * m[1][1] - m[0][1] * m[1][0]
}

fn fmt_vec(v: [f64; 2]) -> String {
    format!("({:+.6}, {:+.6})", v[0], v[1])
}

fn fmt_int_mat(m: IntMat) -> String {
    format!("[[{}, {}], [{}, {}]]", m[0][0], m[0][1], m[1][0], m[1][1])
}

fn angle_deg(a: [f64; 2], b: [f64; 2]) -> f64 {
    cross(a, b).abs().atan2(dot(a, b)).to_degrees()
}

/// Angle between the lines spanned by `a` and `b`, in `[0°, 90°]`.
fn line_angle_deg(a: [f64; 2], b: [f64; 2]) -> f64 {
    cross(a, b).abs().atan2(dot(a, b).abs()).to_degrees()
}

fn describe(out: &mut String, lat: &ReproducingLattice) {
    let rate = flow_rate_scale(lat.flow());
    let b0 = lat.initial_basis();
    let (b1, b2) = b0.basis();
    let m = lat.map();
    let _ =
        writeln!(out, "  map M                 {}  (det {}, trace {})", fmt_int_mat(m), int_det(m), m[0][0] + m[1][1]);
    let _ = writeln!(out, "  B0: b1                {}", fmt_vec(b1));
    let _ = writeln!(out, "      b2                {}", fmt_vec(b2));
    let _ = writeln!(out, "  |b1|/|b2|             {:.4}", norm(b1) / norm(b2));
    let _ = writeln!(out, "  angle(b1, b2)         {:.4}°", angle_deg(b1, b2));
    let r = b0.reduced();
    let (r1, r2) = r.basis();
    let _ =
        writeln!(out, "  reduced aspect        {:.4}  (|b2|/|b1| of the Gauss–Lagrange basis)", norm(r2) / norm(r1));
    if lat.period().is_finite() {
        let _ = writeln!(out, "  period τ              {:.6}  (time, units of 1/L)", lat.period());
        let _ = writeln!(
            out,
            "  τ·G                   {:.4}  (G = largest singular value of L = {:.6})",
            lat.period() * rate,
            rate
        );
        match lat.class() {
            FlowClass::Hyperbolic => {
                let s = lat.flow().discriminant().sqrt();
                let _ = writeln!(
                    out,
                    "  Hencky strain sτ      {:.6}  (= ln μ, μ = {:.6})",
                    s * lat.period(),
                    (s * lat.period()).exp()
                );
            }
            FlowClass::Parabolic => {
                let l = lat.flow().gradient();
                let g = l.iter().flatten().map(|v| v * v).sum::<f64>().sqrt();
                let _ = writeln!(out, "  shear strain γτ       {:.6}  (= Lx/Ly)", g * lat.period());
            }
            FlowClass::Elliptic => {
                let w = (-lat.flow().discriminant()).sqrt();
                let _ = writeln!(
                    out,
                    "  rotation ωτ           {:.6} rad  (full period 2π/ω = {:.6})",
                    w * lat.period(),
                    2.0 * PI / w
                );
            }
            FlowClass::Quiescent => {}
        }
    } else {
        let _ = writeln!(out, "  period τ              ∞  (no flow: the cell never changes)");
    }
    let (tw, w) = lat.worst_image_spacing_with_time();
    let _ = writeln!(
        out,
        "  worst image spacing   {:.4} √A  (min over a period of the shortest lattice vector, at t = {:.4})",
        w, tw
    );
}

/// A human-readable table of the reproducing periodic lattice for `flow` and cell area `area`:
/// flow class, `B0`, `τ` in time and strain units, `M`, aspect ratio, angle, worst image spacing,
/// and for hyperbolic flows the eigen-axes and the automatic choice of `M` (theory.md §7;
/// lattice-table.md; Kraynik & Reinelt 1992; Lees & Edwards 1972; Hunt, Bernardi & Todd 2010).
/// Bad input (non-finite or non-positive `area`) is an [`InputError`].
pub fn try_lattice_report(flow: &LinearFlow, area: f64) -> Result<String, InputError> {
    // the CLI's own names for the model's parameters
    let flag = |e: InputError| if e.what == "area" { InputError { what: "--area".into(), why: e.why } } else { e };
    let lat = ReproducingLattice::new(flow, area).map_err(flag)?;
    let l = flow.gradient();
    let mut out = String::new();
    let _ = writeln!(out, "Reproducing periodic lattice (theory.md §7)");
    let _ = writeln!(
        out,
        "  flow gradient L       [[{:+.6}, {:+.6}], [{:+.6}, {:+.6}]]",
        l[0][0], l[0][1], l[1][0], l[1][1]
    );
    let d = flow.discriminant();
    let class = match lat.class() {
        FlowClass::Quiescent => "quiescent (L = 0): fixed square cell".to_string(),
        FlowClass::Hyperbolic => {
            format!(
                "hyperbolic (Δ = −det L = {d:.6} > 0, s = √Δ = {:.6}): Kraynik–Reinelt / Hunt–Bernardi–Todd",
                d.sqrt()
            )
        }
        FlowClass::Parabolic => "parabolic (Δ = 0, shear): Lees–Edwards".to_string(),
        FlowClass::Elliptic => {
            format!("elliptic (Δ = −det L = {d:.6} < 0, ω = √−Δ = {:.6}): rotating normal-form cell", (-d).sqrt())
        }
    };
    let _ = writeln!(out, "  class                 {class}");
    let _ = writeln!(out, "  cell area A           {area}");
    if let Some((ep, em)) = lat.eigenvectors() {
        let _ = writeln!(out, "  extension axis e+     {}", fmt_vec(ep));
        let _ = writeln!(out, "  compression axis e−   {}", fmt_vec(em));
        let _ = writeln!(out, "  angle(e+, e−)         {:.4}°  (between the axes)", line_angle_deg(ep, em));
        let (b1, _) = lat.initial_basis().basis();
        let _ = writeln!(out, "  tilt of b1 from e+    {:.4}°", line_angle_deg(ep, b1));
    }
    let _ = writeln!(out, "default choice:");
    describe(&mut out, &lat);
    if lat.class() == FlowClass::Hyperbolic {
        let auto = ReproducingLattice::automatic(flow, area)?;
        if auto.map() != lat.map() || auto.initial_basis() != lat.initial_basis() {
            let _ = writeln!(
                out,
                "automatic choice (best worst-case spacing among det-1 maps of trace ≤ {AUTO_MAX_TRACE}):"
            );
            describe(&mut out, &auto);
        } else {
            let _ = writeln!(out, "automatic choice: same as the default");
        }
    }
    Ok(out)
}
