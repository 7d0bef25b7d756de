"""Simulation (the library's Run) into a directory, and read_run."""
import json

import numpy as np
import pytest

import monolayer_sd as m
from conftest import CONFIGS

def scene_text(n=20, area_fraction=0.3, seed=1, strain=0.2, output_every=0.05, contact=""):
    """A random start of `n` spheres in a reproducing cell of simple shear, lubricated, with a
    `[run]` table (and the `contact` table's text, if any)."""
    return f"""
[fluid]
viscosity = 1.0
[particles]
radius = 1.0
random = {{ n = {n}, area_fraction = {area_fraction}, seed = {seed} }}
[domain]
kind = "reproducing"
[flow]
four_roll = {{ lambda = 0.0, rate = 1.0 }}
[hydrodynamics]
lubrication = true
{contact}[run]
strain = {strain}
output_every = {output_every}
"""


SCENE = scene_text()


def test_simulation_writes_a_run_that_read_run_reads(tmp_path):
    sc = m.Scene.from_toml(SCENE)
    assert sc.run["strain"] == 0.2 and sc.run["checkpoint_every"] >= 1
    out = m.Simulation(sc).run(tmp_path / "run")
    for f in ("timeseries.csv", "trajectory.xyz", "summary.json", "checkpoint.json", "snapshot.png"):
        assert (tmp_path / "run" / f).stat().st_size > 0
    ts, summary = m.read_run(tmp_path / "run", as_frame=False)
    assert isinstance(ts, dict)
    assert ts["strain"].dtype == np.float64 and ts["step"].dtype == np.int64
    assert len(ts["strain"]) == summary["outputs"] == 5
    np.testing.assert_allclose(ts["strain"], [0.0, 0.05, 0.1, 0.15, 0.2], atol=1e-12)
    assert np.all(ts["viscosity_ratio"] > 1.0)
    assert summary["method"] == "dense"
    assert summary == json.loads((tmp_path / "run" / "summary.json").read_text())
    assert out.summary == summary


def test_read_run_as_frame_when_pandas_is_there(tmp_path):
    pd = pytest.importorskip("pandas")
    m.Simulation(m.Scene.from_toml(SCENE)).run(tmp_path)
    ts, _ = m.read_run(tmp_path)
    assert isinstance(ts, pd.DataFrame) and "viscosity_ratio" in ts.columns


def test_read_run_of_a_directory_that_is_not_a_run(tmp_path):
    with pytest.raises(ValueError, match="timeseries.csv"):
        m.read_run(tmp_path)


def test_simulation_needs_a_run_table():
    with pytest.raises(ValueError, match="^run"):
        m.Simulation(m.load_scene(CONFIGS / "pair_in_shear.toml"))


def test_states_iterate_the_same_run_as_the_directory(tmp_path):
    """The iterator of states sees exactly the samples the run writes (same numbers as
    timeseries.csv, which is written by the same run)."""
    sim = m.Simulation(m.Scene.from_toml(SCENE))
    states = list(sim.states(out_dir=tmp_path / "it"))
    ts, summary = m.read_run(tmp_path / "it", as_frame=False)
    assert len(states) == len(ts["strain"]) == summary["outputs"]
    for k, s in enumerate(states):
        assert isinstance(s, m.State)
        assert s.positions.shape == (20, 2) and s.lattice.shape == (2, 2)
        assert s.strain == pytest.approx(ts["strain"][k], abs=1e-15)
        assert s.viscosity_ratio == pytest.approx(ts["viscosity_ratio"][k], rel=1e-12)
        assert s.stress[1] == pytest.approx(ts["sigma_xy"][k], rel=1e-12)
    # a separate run written by run() is the same run, bit for bit
    m.Simulation(m.Scene.from_toml(SCENE)).run(tmp_path / "plain")
    assert (tmp_path / "plain" / "timeseries.csv").read_bytes() == (tmp_path / "it" / "timeseries.csv").read_bytes()


def test_callback_sees_every_state_and_can_stop_the_run(tmp_path):
    seen = []
    m.Simulation(m.Scene.from_toml(SCENE)).run(strain=0.1, callback=lambda s: seen.append(s.strain))
    np.testing.assert_allclose(seen, [0.0, 0.05, 0.1], atol=1e-12)
    # stopping at the second state: nothing after it, and no summary (the run is unfinished)
    seen = []

    def stop_early(s):
        seen.append(s.strain)
        return len(seen) < 2

    m.Simulation(m.Scene.from_toml(SCENE)).run(out_dir=tmp_path / "stopped", callback=stop_early)
    assert len(seen) == 2
    assert not (tmp_path / "stopped" / "summary.json").exists()
    # the run stopped at that very output time: its time series ends there
    assert len((tmp_path / "stopped" / "timeseries.csv").read_text().splitlines()) == 1 + 2
    # and the stopped run resumes to the same end as an uninterrupted one
    m.Simulation(m.Scene.from_toml(SCENE)).run(tmp_path / "stopped", resume=True)
    m.Simulation(m.Scene.from_toml(SCENE)).run(tmp_path / "whole")
    assert (tmp_path / "stopped" / "timeseries.csv").read_bytes() == (tmp_path / "whole" / "timeseries.csv").read_bytes()


def test_run_without_directory_or_callback_is_refused():
    with pytest.raises(ValueError, match="out_dir"):
        m.Simulation(m.Scene.from_toml(SCENE)).run()


def test_scene_to_toml_round_trips_and_the_cli_runs_it(tmp_path, cli):
    import subprocess

    sc = m.Scene.from_toml(SCENE)
    text = sc.to_toml()
    again = m.Scene.from_toml(text)
    assert again.to_toml() == text
    np.testing.assert_array_equal(again.suspension.positions, sc.suspension.positions)
    (tmp_path / "scene.toml").write_text(text)
    subprocess.run([str(cli), "run", str(tmp_path / "scene.toml"), "--out", str(tmp_path / "cli")], check=True,
                   capture_output=True)
    m.Simulation(sc).run(tmp_path / "py")
    assert (tmp_path / "cli" / "timeseries.csv").read_bytes() == (tmp_path / "py" / "timeseries.csv").read_bytes()


def test_scene_from_parts_validates_its_tables():
    s = m.Suspension([[-1.05, 0.0], [1.05, 0.0]], flow=m.Flow.four_roll(0.0, 1.0))
    h = m.Hydrodynamics(method="dense", lubrication=True)
    sc = m.Scene.from_parts(s, h, run={"strain": 0.1, "output_every": 0.05}, contact={"model": "hard", "roughness": 0.01})
    assert sc.run["strain"] == 0.1
    assert "[contact]" in sc.to_toml() and 'model = "hard"' in sc.to_toml()
    with pytest.raises(ValueError, match=r"^run\.strain"):
        m.Scene.from_parts(s, h, run={"strain": -1.0})
    with pytest.raises(ValueError, match=r"contact\.roughness"):
        m.Scene.from_parts(s, h, contact={"model": "hard"})
    with pytest.raises(ValueError, match=r"run\.max_step"):
        m.Scene.from_parts(s, h, run={"strain": 1.0, "max_step": [1, 2]})


ROUGH = scene_text(n=100, area_fraction=0.5, seed=3, strain=0.02, output_every=0.01,
                   contact='[contact]\nmodel = "hard"\nroughness = 0.01\n')


def smallest_surface_gap(s):
    """The smallest surface gap / a over all pairs and their periodic images (±2 cells)."""
    x = s.positions
    b = s.lattice
    d = x[:, None, :] - x[None, :, :]
    best = np.inf
    for i in range(-2, 3):
        for j in range(-2, 3):
            r = np.linalg.norm(d + i * b[0] + j * b[1], axis=-1)
            if i == 0 and j == 0:
                np.fill_diagonal(r, np.inf)
            best = min(best, r.min())
    return best / s.radius - 2.0


def test_rough_random_start_is_seeded_above_the_asperities_and_runs_as_the_cli_does(tmp_path, cli):
    """`Suspension.random(..., roughness=δ)` at c = 0.5 with the default method: every surface
    gap at least 2δa (both spheres' asperities clear), the same centres as the scene file with
    that `[contact]` table, and a rough-contact run of it gives the CLI's time series."""
    import subprocess

    delta = 0.01
    s = m.Suspension.random(100, 0.5, flow=m.Flow.four_roll(0.0, 1.0), seed=3, roughness=delta)
    assert s.area_fraction == pytest.approx(0.5, rel=1e-12)
    assert smallest_surface_gap(s) >= 2.0 * delta
    # a smooth start of the same stream is not held to that gap
    smooth = m.Suspension.random(100, 0.5, flow=m.Flow.four_roll(0.0, 1.0), seed=3)
    assert smallest_surface_gap(smooth) < 2.0 * delta
    sc_file = m.Scene.from_toml(ROUGH)
    np.testing.assert_array_equal(s.positions, sc_file.suspension.positions)
    (tmp_path / "rough.toml").write_text(ROUGH)
    subprocess.run([str(cli), "run", str(tmp_path / "rough.toml"), "--out", str(tmp_path / "cli")], check=True,
                   capture_output=True)
    sc = m.Scene.from_parts(s, sc_file.hydrodynamics, run={"strain": 0.02, "output_every": 0.01},
                            contact={"model": "hard", "roughness": delta})
    states = list(m.Simulation(sc).states(out_dir=tmp_path / "py"))
    ts, _ = m.read_run(tmp_path / "py", as_frame=False)
    assert np.all(ts["viscosity_ratio"] > 1.0)
    assert (tmp_path / "cli" / "timeseries.csv").read_bytes() == (tmp_path / "py" / "timeseries.csv").read_bytes()
    # the states carry the contact part of the stress and the order: the time series' columns
    assert len(states) == len(ts["step"])
    for k, st in enumerate(states):
        assert st.contact_stress is not None
        for c, name in enumerate(["xx", "xy", "yy"]):
            assert st.contact_stress[c] == ts[f"contact_sigma_{name}"][k]
        assert st.contact_viscosity_ratio == ts["contact_viscosity_ratio"][k]
        assert st.contact_normal_in_plane == ts["contact_normal_in_plane"][k]
        assert st.contact_normal_out_of_plane == ts["contact_normal_out_of_plane"][k]
        assert st.psi6 == ts["psi6"][k] and st.psi6_local == ts["psi6_local"][k]


def test_a_brownian_scene_runs_as_the_cli_runs_it_and_from_parts_takes_the_table(tmp_path, cli):
    """`[brownian]` reaches the run: the Python run of configs/run_brownian.toml (shortened) has
    the CLI's time series byte for byte, another noise seed gives another run, the table
    survives `to_toml` and `from_parts(brownian=...)`, and its keys are validated there."""
    import subprocess

    text = (CONFIGS / "run_brownian.toml").read_text().replace("strain = 0.5", "strain = 0.05")
    (tmp_path / "b.toml").write_text(text)
    subprocess.run([str(cli), "run", str(tmp_path / "b.toml"), "--out", str(tmp_path / "cli")], check=True,
                   capture_output=True)
    sc = m.Scene.from_toml(text)
    assert "[brownian]" in sc.to_toml() and "peclet = 1.0" in sc.to_toml()
    states = list(m.Simulation(sc).states(out_dir=tmp_path / "py"))
    cli_ts = (tmp_path / "cli" / "timeseries.csv").read_bytes()
    assert cli_ts == (tmp_path / "py" / "timeseries.csv").read_bytes()
    # the states carry the Brownian part of the stress: the CLI's brownian_* columns exactly
    ts, _ = m.read_run(tmp_path / "cli", as_frame=False)
    assert len(states) == len(ts["step"]) == 2
    for k, st in enumerate(states):
        assert st.brownian_stress is not None and np.any(st.brownian_stress != 0.0)
        for c, name in enumerate(["xx", "xy", "yy", "zz"]):
            assert st.brownian_stress[c] == ts[f"brownian_sigma_{name}"][k]
        assert st.brownian_viscosity_ratio == ts["brownian_viscosity_ratio"][k]
        assert st.brownian_normal_in_plane == ts["brownian_normal_in_plane"][k]
        assert st.brownian_normal_out_of_plane == ts["brownian_normal_out_of_plane"][k]
    # the deterministic run of the same start, and another noise stream, differ from it
    det = list(m.Simulation(m.Scene.from_toml(text.split("[brownian]")[0])).states(out_dir=tmp_path / "det"))
    assert all(st.brownian_stress is None and st.brownian_viscosity_ratio is None for st in det)
    assert (tmp_path / "det" / "timeseries.csv").read_bytes() != cli_ts
    parts = m.Scene.from_parts(sc.suspension, sc.hydrodynamics,
                               run={"strain": 0.05, "output_every": 0.05, "max_step": 0.005, "scheme": "euler",
                                    "checkpoint_every": 20},
                               brownian={"peclet": 1.0, "seed": 2})
    assert "[brownian]" in parts.to_toml() and "seed = 2" in parts.to_toml()
    m.Simulation(parts).run(tmp_path / "seed2")
    assert (tmp_path / "seed2" / "timeseries.csv").read_bytes() != cli_ts
    with pytest.raises(ValueError, match=r"brownian"):
        m.Scene.from_parts(sc.suspension, sc.hydrodynamics, run={"strain": 0.05, "output_every": 0.05,
                                                                  "scheme": "euler"},
                           brownian={"peclet": 1.0, "kt": 1.0})
