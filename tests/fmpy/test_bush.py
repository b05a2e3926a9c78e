"""The hydro-bush scenes through the FMU: chosen by the `scene` parameter, and packed as a
standalone FMU with `eulerbush fmu --scene FILE`."""
import json
import os
import subprocess
import zipfile

import fmpy
import numpy as np
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from conftest import ROOT

EXE = os.path.join(ROOT, "target", "release", "eulerbush")
F, A = 200.0, 5e-3
W = 2 * np.pi * F


def fit_kc(t, x, v, f, t0):
    m = t >= t0
    k, c = np.linalg.lstsq(np.vstack([x[m], v[m]]).T, -f[m], rcond=None)[0]
    return k, c


def test_bush_model1_through_the_fmu_gives_the_command_lines_k_and_c(fmu_path, tmp_path):
    """`scene = "bush-model1"` at 24 cells, driven by the sine of the preset (5 mm, 200 Hz)
    for four periods through simulate_fmu, against `eulerbush run` of the same scene, both
    fitted over periods 3 and 4. The fluid's start-up transient has not died out by then
    (per-period K still swings by 5 % at this grid, docs/bush.md), so the command line
    starts the same way as the FMU, which gets the sine from rest: impulsively
    (`drive.ramp_periods = 0`), and with the FMU's time step (h = 4 us in two sub-steps:
    the numerical part of C depends on the step). Then K agrees within 2 % and C within 3 %:
    without input derivatives the FMU reconstructs the input's rate from the last two
    inputs, so the shaft is not one communication step h late (which would take K h,
    7 % of C here, off the fitted C)."""
    cli = tmp_path / "cli"
    p = subprocess.run([EXE, "run", "bush-model1", "--set", "grid.cells=24", "--set", "drive.periods=4",
                        "--set", "drive.skip_periods=2", "--set", "drive.ramp_periods=0", "--set", "time.dt_max=2e-6", "--quiet", "--out", str(cli)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    s = json.load(open(cli / "summary.json"))
    k_cli, c_cli = s["K_N_per_m"], s["C_Ns_per_m"]
    stop, h = 4 / F, 4e-6
    t = np.linspace(0, stop, 20001)
    sig = np.array(list(zip(t, A * np.sin(W * t))), dtype=[("time", float), ("shaft.x", float)])
    r = fmpy.simulate_fmu(fmu_path, start_time=0, stop_time=stop, step_size=h, output_interval=h,
                          input=sig, start_values={"scene": "bush-model1", "grid.cells": 24},
                          output=["force.x", "shaft.x", "solver.time_step"])
    tt = r["time"]
    assert np.allclose(r["solver.time_step"][1:], 2e-6, rtol=1e-9), r["solver.time_step"][:5]
    assert np.all(np.isfinite(r["force.x"]))
    k, c = fit_kc(tt, A * np.sin(W * tt), A * W * np.cos(W * tt), r["force.x"], 2 / F)
    assert abs(k / k_cli - 1) < 0.02, (k, k_cli)
    assert abs(c / c_cli - 1) < 0.03, (c, k * h, c_cli)


def test_standalone_bush_model2_fmu(fmu_path, tmp_path):
    """`eulerbush show bush-model2` saved and packed with `eulerbush fmu --scene`: the FMU
    validates, has a GUID of its own (the general FMU's differs, and so does a pack of
    another scene), its start values are the scene's, and it runs the bush with its
    fluid."""
    scene = tmp_path / "model2.toml"
    p = subprocess.run([EXE, "show", "bush-model2"], capture_output=True, text=True)
    assert p.returncode == 0
    scene.write_text(p.stdout)
    p = subprocess.run([EXE, "fmu", "--scene", str(scene), "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    fmu = str(tmp_path / "EulerBush.fmu")
    assert validate_fmu(fmu) == []
    with zipfile.ZipFile(fmu) as z:
        assert "resources/default_scene.toml" in z.namelist()
    md = read_model_description(fmu)
    assert md.guid != read_model_description(fmu_path).guid
    other = tmp_path / "m1"
    p = subprocess.run([EXE, "show", "bush-model1"], capture_output=True, text=True)
    (tmp_path / "model1.toml").write_text(p.stdout)
    p = subprocess.run([EXE, "fmu", "--scene", str(tmp_path / "model1.toml"), "--out", str(other)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert read_model_description(str(other / "EulerBush.fmu")).guid not in (md.guid, read_model_description(fmu_path).guid)
    start = {v.name: v.start for v in md.modelVariables}
    assert int(start["grid.cells"]) == 160
    assert float(start["materials.fluid.viscosity"]) == 7.7e-3
    assert float(start["axial_length"]) == 0.05
    # 1 mm of shaft motion in 0.5 ms at a coarse grid: the bush pushes back, finitely
    stop = 5e-4
    sig = np.array([(0.0, 0.0), (stop, 1e-3)], dtype=[("time", float), ("shaft.x", float)])
    r = fmpy.simulate_fmu(fmu, stop_time=stop, step_size=5e-6, output_interval=5e-6, input=sig,
                          start_values={"grid.cells": 32}, output=["force.x"])
    f = r["force.x"]
    assert np.all(np.isfinite(f))
    assert f[-1] < 0, f[-1]
