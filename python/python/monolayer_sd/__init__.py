"""monolayer_sd: Accelerated Stokesian Dynamics of a monolayer of rigid spheres (centres in the
plane z = 0, 3D fluid), free or doubly periodic, in any 2D linear flow — the Rust library's
solvers from Python, numpy in, numpy out.

The names are the scene file's keys (``particles.radius``, ``domain.lattice``,
``hydrodynamics.tolerance``, ...), so one set of names serves TOML, the CLI and Python::

    import numpy as np, monolayer_sd as m
    s = m.Suspension(np.array([[-1.05, 0.0], [1.05, 0.0]]))
    r = m.solve(s, m.Flow.gradient([[0, 1], [0, 0]]), m.Hydrodynamics(method="dense", lubrication=False))
    r.velocity, r.angular_velocity, r.stresslet        # (N, 2), (N,), (N, 4) = xx, xy, yy, zz

Bad input raises ``ValueError`` with the library's message (which names the key); a failed
solve raises ``RuntimeError``. Solves release the GIL; ``set_num_threads(n)`` sets the threads.
"""

from __future__ import annotations

import csv
import json
import os
from typing import Any, Callable, Dict, Iterator, NamedTuple, Optional, Union

import numpy as np

from ._native import (
    FarFieldOperator,
    Flow,
    Hydrodynamics,
    NearFieldOperator,
    Result,
    Scene,
    Suspension,
    __version__,
    far_field_operator,
    get_num_threads,
    load_scene,
    near_field_operator,
    set_num_threads,
    solve,
)
from . import _native

__all__ = [
    "Flow",
    "Suspension",
    "Hydrodynamics",
    "Result",
    "Scene",
    "Simulation",
    "State",
    "RunOutput",
    "solve",
    "load_scene",
    "read_run",
    "far_field_mobility",
    "near_field_resistance",
    "near_field_sparse",
    "far_field_operator",
    "near_field_operator",
    "FarFieldOperator",
    "NearFieldOperator",
    "set_num_threads",
    "get_num_threads",
    "__version__",
]

PathLike = Union[str, "os.PathLike[str]"]


def _linear_operator(native: Any, symmetric: bool = True):
    from scipy.sparse.linalg import LinearOperator

    class _Native(LinearOperator):
        def __init__(self, op: Any) -> None:
            self.native = op
            super().__init__(dtype=np.dtype(np.float64), shape=op.shape)

        def _matvec(self, x):  # type: ignore[override]
            return self.native.matvec(np.ascontiguousarray(np.ravel(x), dtype=np.float64))

        def _rmatvec(self, x):  # type: ignore[override]
            return self._matvec(x)  # both operators are symmetric

        def _adjoint(self):  # type: ignore[override]
            return self

    return _Native(native)


def far_field_mobility(
    suspension: Suspension,
    method: Optional[str] = None,
    tolerance: float = 1e-4,
    ewald_xi: Optional[float] = None,
):
    """The far-field grand mobility M∞ of ``suspension`` as a ``scipy.sparse.linalg.LinearOperator``
    of shape (6N, 6N), applied in Rust (GIL released). Reduced units a = μ = 1; per particle the
    generalised forces (F_x, F_y, T_z, s1, s2, s3) on the fluid → (U − u∞, Ω − Ω∞, e1, e2, e3).

    ``method``: ``"pairwise"`` (free space, exact, O(N²) per apply; the default there),
    ``"fast"`` (periodic: particle-mesh Ewald to relative accuracy ``tolerance``; the default
    there) or ``"dense"`` (the explicit matrix of the dense solver, either domain).
    ``.native`` is the underlying :class:`FarFieldOperator`."""
    return _linear_operator(far_field_operator(suspension, method, tolerance, ewald_xi))


def near_field_resistance(suspension: Suspension, lubrication_cutoff: Optional[float] = None):
    """The near-field resistance R_nf = Σ_pairs (R2B − R2B∞) of ``suspension`` (pairs closer than
    ``lubrication_cutoff`` radii, default 4) as a ``LinearOperator`` (6N, 6N), reduced units,
    the same ordering as :func:`far_field_mobility`. ``.native`` is the :class:`NearFieldOperator`."""
    return _linear_operator(near_field_operator(suspension, lubrication_cutoff))


def near_field_sparse(suspension: Suspension, lubrication_cutoff: Optional[float] = None):
    """R_nf as a ``scipy.sparse.bsr_matrix`` with 6×6 blocks (the library's own storage)."""
    from scipy.sparse import bsr_matrix

    op = near_field_operator(suspension, lubrication_cutoff)
    data, indices, indptr = op.bsr_parts()
    return bsr_matrix((data, indices, indptr), shape=op.shape)


class RunOutput(NamedTuple):
    """What :func:`read_run` returns."""

    timeseries: Any
    """``timeseries.csv`` as a dict of numpy columns (or a pandas DataFrame)."""
    summary: Optional[Dict[str, Any]]
    """``summary.json`` as a dict (None while the run is unfinished)."""


_INT_COLUMNS = {"step", "overlaps"}


def read_run(out_dir: PathLike, as_frame: Optional[bool] = None) -> RunOutput:
    """Reads a run directory written by ``monolayer-sd run`` or :meth:`Simulation.run`.

    Returns ``RunOutput(timeseries, summary)``: the time series as a dict of numpy arrays, one per
    column (``step, time, strain, sigma_xx, sigma_xy, sigma_yy, sigma_zz, viscosity,
    viscosity_ratio, normal_in_plane, normal_out_of_plane, min_gap, overlaps``; NaN where a
    quantity is undefined), or a pandas DataFrame when pandas is installed (``as_frame=None``) or
    asked for (``as_frame=True``); and ``summary.json`` as a dict."""
    out_dir = os.fspath(out_dir)
    path = os.path.join(out_dir, "timeseries.csv")
    if not os.path.exists(path):
        raise ValueError(f"{path}: cannot be read: no timeseries.csv (is {out_dir!r} a run directory?)")
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path}: is empty")
    header, body = rows[0], rows[1:]
    cols: Dict[str, np.ndarray] = {}
    for k, name in enumerate(header):
        vals = [r[k] if k < len(r) else "" for r in body]
        if name in _INT_COLUMNS:
            cols[name] = np.array([int(v) for v in vals], dtype=np.int64)
        else:
            cols[name] = np.array([float(v) if v != "" else np.nan for v in vals], dtype=np.float64)
    series: Any = cols
    if as_frame is not False:
        try:
            import pandas as pd  # type: ignore[import-not-found]

            series = pd.DataFrame(cols)
        except ImportError:
            if as_frame:
                raise
    spath = os.path.join(out_dir, "summary.json")
    summary = None
    if os.path.exists(spath):
        with open(spath) as f:
            summary = json.load(f)
    return RunOutput(series, summary)


class State(NamedTuple):
    """A run at one output time (what :meth:`Simulation.states` yields and a
    :meth:`Simulation.run` callback receives). Physical units of the scene; NaN-free: quantities
    that are undefined (free space, no strain) are None."""

    step: int
    """Accepted steps so far."""
    time: float
    strain: float
    """Strain G·t."""
    positions: np.ndarray
    """Centres, (N, 2)."""
    lattice: Optional[np.ndarray]
    """The cell's basis at this time, rows b1, b2 (2, 2); None in free space."""
    stress: Optional[np.ndarray]
    """Particle stress Σᵖ (xx, xy, yy, zz), force/length; None in free space."""
    viscosity_ratio: Optional[float]
    normal_in_plane: Optional[float]
    normal_out_of_plane: Optional[float]
    min_gap: float
    """Smallest surface gap, in radii."""
    overlaps: int
    contacts_per_particle: float
    contact_stress: Optional[np.ndarray]
    """Runs with a contact model: the contact part of ``stress`` (xx, xy, yy, zz), force/length,
    as ``timeseries.csv``'s ``contact_sigma_*``; None without one or in free space."""
    contact_viscosity_ratio: Optional[float]
    """Its viscosity ratio (``contact_viscosity_ratio``); None where undefined."""
    contact_normal_in_plane: Optional[float]
    contact_normal_out_of_plane: Optional[float]
    psi6: float
    """Global bond-orientational order |⟨ψ₆⟩| (``timeseries.csv``'s ``psi6``)."""
    psi6_local: float
    """Mean local order ⟨|ψ₆,i|⟩ (``psi6_local``)."""
    brownian_stress: Optional[np.ndarray]
    """Brownian runs: the Brownian part of ``stress`` (xx, xy, yy, zz), force/length — the mean of
    the output interval's random-finite-difference estimates, as ``timeseries.csv``'s
    ``brownian_sigma_*``; None for a deterministic run or in free space."""
    brownian_viscosity_ratio: Optional[float]
    """Its viscosity ratio (``brownian_viscosity_ratio``); None where undefined."""
    brownian_normal_in_plane: Optional[float]
    brownian_normal_out_of_plane: Optional[float]


class Simulation:
    """A time-dependent run of a scene's ``[run]`` table (the library's ``Run``, as
    ``monolayer-sd run`` drives it)."""

    def __init__(self, scene: Scene, method: Optional[str] = None) -> None:
        if not isinstance(scene, Scene):
            raise TypeError("Simulation(scene): pass a Scene (monolayer_sd.load_scene(path))")
        if scene.run is None:
            raise ValueError("run: the scene has no [run] table (strain, output_every, ...)")
        self.scene = scene
        self.method = method

    def run(
        self,
        out_dir: Optional[PathLike] = None,
        strain: Optional[float] = None,
        callback: Optional[Callable[[State], Optional[bool]]] = None,
        resume: bool = False,
        progress: bool = False,
    ) -> Optional[RunOutput]:
        """Runs to ``strain`` (default the scene's ``run.strain``) with the GIL released.

        With ``out_dir`` it writes ``timeseries.csv``, ``trajectory.xyz``, the plots,
        ``checkpoint.json`` and ``summary.json`` there (``resume=True`` continues from the
        checkpoint) and returns :func:`read_run` of the directory; without, nothing is written
        and None is returned. ``callback(state)`` is called at every output time with a
        :class:`State`; returning ``False`` stops the run there (what was written stays, the
        last checkpoint can be resumed). Every call is a new run from the scene's start (strain
        0), unless ``resume=True`` continues from ``out_dir``'s checkpoint: the Simulation keeps
        no state between calls."""
        if callback is None:
            if out_dir is None:
                raise ValueError("out_dir: give an output directory or a callback (else the run is lost)")
            _native.run_scene(self.scene, os.fspath(out_dir), resume, self.method, progress, strain)
            return read_run(out_dir)
        states = self.states(out_dir=out_dir, strain=strain, resume=resume)
        try:
            for state in states:
                if callback(state) is False:
                    break
        finally:
            states.close()
        if out_dir is None:
            return None
        return read_run(out_dir)

    def states(
        self,
        out_dir: Optional[PathLike] = None,
        strain: Optional[float] = None,
        resume: bool = False,
    ) -> "Iterator[State]":
        """The run's states at its output times, as an iterator (the run steps on its own thread,
        one state ahead; ``next`` waits with the GIL released). ``out_dir`` as in :meth:`run`.
        Stop early with ``.close()`` (or by dropping the iterator). Like :meth:`run`, each call
        starts a new run from the scene's start (strain 0), not from where an earlier call
        ended, unless ``resume=True`` continues from ``out_dir``'s checkpoint."""
        native = _native.run_states(
            self.scene, None if out_dir is None else os.fspath(out_dir), resume, self.method, strain
        )
        return _States(native)


class _States:
    """Iterator of :class:`State` over a native ``RunStates``."""

    def __init__(self, native: Any) -> None:
        self.native = native

    def __iter__(self) -> "_States":
        return self

    def __next__(self) -> State:
        d = self.native.__next__()
        if d is None:
            raise StopIteration
        return State(**d)

    def close(self) -> None:
        """Stops the run at its next output time and waits for it."""
        self.native.close()

    @property
    def summary(self) -> Optional[Dict[str, Any]]:
        """``summary.json`` as a dict once a run with an output directory finished."""
        s = self.native.summary
        return None if s is None else json.loads(s)
