//! Runs driven from Python: the library's `run::Run` on its own thread, its samples handed to
//! Python one output time at a time (an iterator of states, or a callback), the GIL released
//! while the run steps.

use crate::arrays::array_n2;
use crate::errors::run_err;
use crate::pool::on_pool;
use monolayer_sd::brownian::motion::BrownianSettings;
use monolayer_sd::contact::resolve::LcpMethod;
use monolayer_sd::contact::ContactModel;
use monolayer_sd::dynamics::{Cell, Simulation};
use monolayer_sd::output::{Frame, Sample};
use monolayer_sd::run::{digest, Observer, Run, RunSettings, Stopped};
use monolayer_sd::solver::HydrodynamicSettings;
use monolayer_sd::system::Suspension as RsSuspension;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Mutex;
use std::thread::JoinHandle;

/// Everything a run needs, resolved (no TOML): what `monolayer-sd run` builds from a scene.
pub(crate) struct RunJob {
    pub suspension: RsSuspension,
    pub cell: Cell,
    pub hydrodynamics: HydrodynamicSettings,
    pub settings: RunSettings,
    pub contact: ContactModel,
    /// `[brownian]` (`None`: deterministic).
    pub brownian: Option<BrownianSettings>,
    /// The scene's text (its digest stamps the checkpoint).
    pub text: String,
    /// Standard outputs and checkpoints go here; `None`: nothing is written.
    pub out_dir: Option<PathBuf>,
    pub resume: bool,
    pub progress: bool,
}

/// One output time of a run, as sent from the run's thread.
pub(crate) struct StateMsg {
    sample: Sample,
    positions: Vec<[f64; 2]>,
    lattice: Option<[[f64; 2]; 2]>,
}

/// Runs `job` as the CLI does (solver, LCP method by solver, contact model, outputs, resume),
/// calling `observer` at every output time; returns the summary's text when an output
/// directory was given. A run the observer stopped ends with [`Stopped`].
pub(crate) fn execute(job: RunJob, observer: Option<Observer<'_>>) -> anyhow::Result<Option<String>> {
    use anyhow::Context;
    let solver = job.hydrodynamics.build();
    let lcp = LcpMethod::for_hydrodynamics(&job.hydrodynamics);
    let mut sim = Simulation::new(solver.as_ref(), job.suspension, job.cell, job.settings.step)?
        .with_contact(job.contact, lcp)?;
    if let Some(b) = job.brownian {
        sim = sim.with_brownian(b, job.hydrodynamics.lubrication)?;
    }
    let mut run = Run::from_simulation(sim, job.settings);
    run.describe_solver(&job.hydrodynamics.describe());
    if let Some(dir) = &job.out_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        run.add_standard_outputs(dir, &digest(&job.text));
    } else if job.resume {
        anyhow::bail!(monolayer_sd::error::InputError::new("resume", "needs out_dir (the checkpoint is there)"));
    }
    if let Some(o) = observer {
        run.observe(o);
    }
    run.show_progress(job.progress);
    if job.resume {
        run.resume()?;
    } else {
        run.start()?;
    }
    run.run_to_end()?;
    match &job.out_dir {
        Some(dir) => {
            let p = dir.join("summary.json");
            Ok(Some(std::fs::read_to_string(&p).with_context(|| format!("reading back {}", p.display()))?))
        }
        None => Ok(None),
    }
}

/// An iterator over the states of a run (`Simulation.states()`): each `next` lets the run go on
/// from the state handed out last and waits (GIL released) for its next output time, returned
/// as a dict; the run steps on its own thread and waits at each output time for Python. `close`
/// stops it at the state handed out last (dropping the iterator too, at the next one); the
/// outputs written so far stay, and the last checkpoint can be resumed.
#[pyclass(module = "monolayer_sd", name = "RunStates")]
pub struct RunStates {
    rx: Mutex<Option<Receiver<StateMsg>>>,
    /// Python's answer to the last state handed out: go on (`true`) or stop there.
    ack: Mutex<Option<SyncSender<bool>>>,
    /// A state was handed out and not yet answered.
    pending: std::sync::atomic::AtomicBool,
    handle: Mutex<Option<JoinHandle<anyhow::Result<Option<String>>>>>,
    summary: Mutex<Option<String>>,
}

impl RunStates {
    pub(crate) fn spawn(job: RunJob) -> Self {
        let (tx, rx): (SyncSender<StateMsg>, Receiver<StateMsg>) = sync_channel(1);
        let (ack_tx, ack_rx) = sync_channel::<bool>(1);
        let handle = std::thread::spawn(move || {
            on_pool(move || {
                let feed = move |s: &Sample, f: &Frame| -> bool {
                    let msg = StateMsg {
                        sample: s.clone(),
                        positions: f.positions.to_vec(),
                        lattice: f.lattice.map(|l| {
                            let (b1, b2) = l.basis();
                            [b1, b2]
                        }),
                    };
                    // wait for Python's answer, so a stop takes effect at this very output time;
                    // a closed channel (the iterator dropped) is a stop too
                    tx.send(msg).is_ok() && ack_rx.recv().unwrap_or(false)
                };
                execute(job, Some(Box::new(feed)))
            })
        });
        Self {
            rx: Mutex::new(Some(rx)),
            ack: Mutex::new(Some(ack_tx)),
            pending: std::sync::atomic::AtomicBool::new(false),
            handle: Mutex::new(Some(handle)),
            summary: Mutex::new(None),
        }
    }

    /// Answers the state handed out last (if any): go on or stop there.
    fn answer(&self, go_on: bool) {
        if self.pending.swap(false, std::sync::atomic::Ordering::SeqCst) {
            if let Ok(g) = self.ack.lock() {
                if let Some(a) = g.as_ref() {
                    let _ = a.send(go_on);
                }
            }
        }
    }

    /// Waits for the run's thread; a stop asked for by `close` is not an error.
    fn join(&self, py: Python<'_>, stopped_ok: bool) -> PyResult<()> {
        let Some(h) = self.handle.lock().ok().and_then(|mut g| g.take()) else { return Ok(()) };
        let result = py.detach(move || h.join());
        match result {
            Err(_) => Err(pyo3::exceptions::PyRuntimeError::new_err("the run's thread panicked")),
            Ok(Ok(summary)) => {
                if let Ok(mut g) = self.summary.lock() {
                    *g = summary;
                }
                Ok(())
            }
            Ok(Err(e)) if stopped_ok && e.downcast_ref::<Stopped>().is_some() => Ok(()),
            Ok(Err(e)) => Err(run_err(e)),
        }
    }
}

fn state_dict<'py>(py: Python<'py>, m: StateMsg) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let s = &m.sample;
    d.set_item("step", s.step)?;
    d.set_item("time", s.time)?;
    d.set_item("strain", s.strain)?;
    d.set_item("positions", array_n2(py, &m.positions)?)?;
    match m.lattice {
        Some(b) => d.set_item("lattice", array_n2(py, &b)?)?,
        None => d.set_item("lattice", py.None())?,
    }
    match &s.stress {
        Some(t) => d.set_item("stress", numpy::PyArray1::from_vec(py, vec![t.xx, t.xy, t.yy, t.zz]))?,
        None => d.set_item("stress", py.None())?,
    }
    let r = s.response.as_ref();
    d.set_item("viscosity_ratio", r.map(|r| r.viscosity_ratio))?;
    d.set_item("normal_in_plane", r.map(|r| r.normal_in_plane))?;
    d.set_item("normal_out_of_plane", r.map(|r| r.normal_out_of_plane))?;
    d.set_item("min_gap", s.min_gap)?;
    d.set_item("overlaps", s.overlaps)?;
    d.set_item("contacts_per_particle", s.contacts_per_particle)?;
    // the contact part of the stress and of each measure (timeseries.csv's contact_* columns)
    let c = s.contact.as_ref();
    match c.map(|c| c.stress) {
        Some(t) => d.set_item("contact_stress", numpy::PyArray1::from_vec(py, vec![t.xx, t.xy, t.yy, t.zz]))?,
        None => d.set_item("contact_stress", py.None())?,
    }
    let cr = c.and_then(|c| c.response.as_ref());
    d.set_item("contact_viscosity_ratio", cr.map(|r| r.viscosity_ratio))?;
    d.set_item("contact_normal_in_plane", cr.map(|r| r.normal_in_plane))?;
    d.set_item("contact_normal_out_of_plane", cr.map(|r| r.normal_out_of_plane))?;
    d.set_item("psi6", s.psi6)?;
    d.set_item("psi6_local", s.psi6_local)?;
    // the Brownian part of the stress and of each measure (timeseries.csv's brownian_* columns)
    let b = s.brownian.as_ref();
    match b.map(|b| b.stress) {
        Some(t) => d.set_item("brownian_stress", numpy::PyArray1::from_vec(py, vec![t.xx, t.xy, t.yy, t.zz]))?,
        None => d.set_item("brownian_stress", py.None())?,
    }
    let br = b.and_then(|b| b.response.as_ref());
    d.set_item("brownian_viscosity_ratio", br.map(|r| r.viscosity_ratio))?;
    d.set_item("brownian_normal_in_plane", br.map(|r| r.normal_in_plane))?;
    d.set_item("brownian_normal_out_of_plane", br.map(|r| r.normal_out_of_plane))?;
    Ok(d)
}

#[pymethods]
impl RunStates {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    /// The next state (dict), or StopIteration at the end of the run (after which `summary`
    /// holds `summary.json`'s text when the run wrote a directory).
    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.answer(true);
        let taken = self.rx.lock().map_err(|_| pyo3::exceptions::PyRuntimeError::new_err("lock poisoned"))?.take();
        let got = match taken {
            None => None,
            Some(rx) => {
                // the receiver travels with the wait (it is Send, not Sync) and comes back
                let (rx, got) = py.detach(move || {
                    let got = rx.recv().ok();
                    (rx, got)
                });
                if got.is_some() {
                    if let Ok(mut g) = self.rx.lock() {
                        *g = Some(rx);
                    }
                }
                got
            }
        };
        match got {
            Some(m) => {
                self.pending.store(true, std::sync::atomic::Ordering::SeqCst);
                Ok(Some(state_dict(py, m)?))
            }
            None => {
                // the run ended (or was closed): its result, errors raised here
                self.join(py, true)?;
                Ok(None)
            }
        }
    }

    /// Stops the run at its next output time and waits for its thread (outputs written so far
    /// stay; the last checkpoint can be resumed).
    fn close(&self, py: Python<'_>) -> PyResult<()> {
        self.answer(false);
        if let Ok(mut g) = self.ack.lock() {
            g.take();
        }
        if let Ok(mut g) = self.rx.lock() {
            g.take();
        }
        self.join(py, true)
    }

    /// `summary.json`'s text once a run with an output directory has finished, else None.
    #[getter]
    fn summary(&self) -> Option<String> {
        self.summary.lock().ok().and_then(|g| g.clone())
    }
}

impl Drop for RunStates {
    fn drop(&mut self) {
        // closing both channels makes the run stop at its next output time; don't block here
        if let Ok(mut g) = self.ack.lock() {
            g.take();
        }
        if let Ok(mut g) = self.rx.lock() {
            g.take();
        }
    }
}
