//! The resolved scene written back as TOML ([`Scene::to_toml`]).

use super::{contact_table, run_table, Scene};
use crate::brownian::motion::Temperature;
use crate::solver::Method;
use crate::system::{Domain, HydrodynamicLevel};

impl Scene {
    /// The resolved scene as TOML: every default filled in, the centres explicit (a random start
    /// written out), the flow as its gradient and a reproducing cell by its area. Parsing it
    /// back ([`Scene::from_toml_str`]) gives the same suspension, settings and run bit for bit
    /// (floats are written in Rust's shortest round-trip form), so it is the scene's
    /// provenance record and a way to hand a scene built in code to the CLI.
    pub fn to_toml(&self) -> String {
        use toml::{Table, Value};
        fn rows(v: &[[f64; 2]]) -> Value {
            Value::Array(v.iter().map(|p| Value::Array(vec![f(p[0]), f(p[1])])).collect())
        }
        let s = &self.suspension;
        let mut doc = Table::new();
        doc.insert("fluid".into(), table(vec![("viscosity", f(s.viscosity()))]));
        let mut particles = vec![("radius", f(s.radius())), ("positions", rows(s.positions()))];
        if s.forces().iter().flatten().any(|v| *v != 0.0) {
            particles.push(("forces", rows(s.forces())));
        }
        if s.torques().iter().any(|v| *v != 0.0) {
            particles.push(("torques", Value::Array(s.torques().iter().map(|t| f(*t)).collect())));
        }
        doc.insert("particles".into(), table(particles));
        let domain = match (&self.cell, s.domain()) {
            (Some(r), _) => table(vec![("kind", "reproducing".into()), ("area", f(r.area()))]),
            (None, Domain::Unbounded) => table(vec![("kind", "unbounded".into())]),
            (None, Domain::Periodic(l)) => {
                let (b1, b2) = l.basis();
                table(vec![("kind", "periodic".into()), ("lattice", rows(&[b1, b2]))])
            }
        };
        doc.insert("domain".into(), domain);
        doc.insert("flow".into(), table(vec![("gradient", rows(&s.flow().gradient()))]));
        let h = &self.hydrodynamics;
        let mut hydro = vec![
            (
                "level",
                match s.level() {
                    HydrodynamicLevel::FTS => "FTS",
                    HydrodynamicLevel::FT => "FT",
                }
                .into(),
            ),
            ("lubrication", Value::Boolean(h.lubrication.is_some())),
            (
                "method",
                match h.method {
                    Method::Dense => "dense",
                    Method::Fast => "fast",
                }
                .into(),
            ),
        ];
        // the fast solver's tolerance; a dense scene refuses the key
        if h.method == Method::Fast {
            hydro.push(("tolerance", f(h.fast.tolerance)));
        }
        if let Some(l) = &h.lubrication {
            hydro.push(("lubrication_cutoff", f(l.cutoff())));
        }
        if let Some(xi) = h.fast.ewald_xi {
            hydro.push(("ewald_xi", f(xi)));
        }
        doc.insert("hydrodynamics".into(), table(hydro));
        if let Some(c) = contact_table(&self.contact) {
            doc.insert("contact".into(), c);
        }
        if let Some(r) = &self.run {
            doc.insert("run".into(), run_table(r));
        }
        if let Some(b) = &self.brownian {
            // a seed read from TOML fits an i64
            let seed = toml::Value::Integer(i64::try_from(b.seed).unwrap_or(i64::MAX));
            let temperature = match b.temperature {
                Temperature::Peclet(pe) => ("peclet", f(pe)),
                Temperature::ThermalEnergy(kt) => ("kt", f(kt)),
            };
            let mut items = vec![temperature, ("seed", seed)];
            if let Some(t) = b.equilibration {
                items.push(("equilibration", f(t)));
            }
            doc.insert("brownian".into(), table(items));
        }
        let body = toml::to_string(&doc).expect("a table of numbers, strings and arrays serialises");
        format!(
            "# the resolved scene (monolayer-sd {}): every default filled in, centres explicit\n{body}",
            env!("CARGO_PKG_VERSION")
        )
    }
}

pub(super) fn f(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

pub(super) fn table(items: Vec<(&str, toml::Value)>) -> toml::Value {
    toml::Value::Table(items.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
}
