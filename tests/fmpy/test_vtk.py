"""`eulerbush run --vtk N` read back by VTK's own XML reader (the one ParaView uses), an
implementation independent of ours: the series is complete, every file parses, and the
fields say what the physics says (fractions add up to one, the rigid shaft's points move
with the shaft, det B = 1 in the rubber's Gauss points). The velocity of central differences lives at
half steps: a frame at t holds v(t - dt / 2)."""
import json
import os
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy

from conftest import ROOT

EXE = os.path.join(ROOT, "target", "release", "eulerbush")


def test_vtk_series_reads_back_in_vtk(tmp_path):
    amp, freq, end = 5e-3, 200.0, 3e-4
    p = subprocess.run([EXE, "run", "bush-model1", "--set", "grid.cells=32", "--set", f"time.end={end}",
                        "--set", "drive.ramp_periods=0", "--vtk", "20", "--quiet", "--out", str(tmp_path)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    vdir = tmp_path / "vtk"
    summary = json.load(open(tmp_path / "summary.json"))
    dt = end / summary["steps"]
    assert abs(summary["dt_min_s"] / summary["dt_max_s"] - 1) < 1e-12
    sets = ET.parse(vdir / "bush-model1.pvd").getroot().findall("./Collection/DataSet")
    assert len(sets) >= 3
    times = [float(d.get("timestep")) for d in sets]
    assert times[0] == 0.0 and abs(times[-1] - end) < 1e-12 and np.all(np.diff(times) > 0)
    for d, t in zip(sets, times):
        r = vtk.vtkXMLImageDataReader()
        r.SetFileName(str(vdir / d.get("file")))
        r.Update()
        img = r.GetOutput()
        assert img.GetNumberOfCells() == 32 * 32
        assert img.GetNumberOfPoints() == 33 * 33
        cd, pd = img.GetCellData(), img.GetPointData()
        tv = vtk_to_numpy(img.GetFieldData().GetArray("TimeValue"))
        assert tv[0] == t
        frac = {m: vtk_to_numpy(cd.GetArray(f"fraction_{m}")) for m in ["shaft", "housing", "rubber", "fluid"]}
        total = sum(frac.values())
        assert np.max(np.abs(total - 1)) < 1e-12
        assert frac["fluid"].sum() > 0
        # the shaft's points move with the shaft: v = A w cos(w (t - dt / 2)) along x
        vel = vtk_to_numpy(pd.GetArray("velocity"))
        pts = vtk_to_numpy(img.GetPoints().GetData()) if img.GetPoints() else None
        if pts is None:
            ox, oy, _ = img.GetOrigin()
            sx, sy, _ = img.GetSpacing()
            ii, jj = np.meshgrid(np.arange(33), np.arange(33))
            pts = np.stack([ox + sx * ii.ravel(), oy + sy * jj.ravel()], axis=1)
        w = 2 * np.pi * freq
        xs = amp * np.sin(w * t)
        inside = np.hypot(pts[:, 0] - xs, pts[:, 1]) < 0.012 - 2 * 82e-3 / 32
        assert inside.sum() > 10
        if t > 0:
            assert np.allclose(vel[inside, 0], amp * w * np.cos(w * (t - dt / 2)), rtol=1e-9, atol=1e-12)
        assert np.allclose(vel[inside, 1:], 0.0, atol=1e-12)
        # B: symmetric; each Gauss point's B has det 1 (incompressible rubber), so their
        # cell mean has det >= 1 (Minkowski's determinant inequality), and near 1 while
        # B varies little across a cell (measured at the last frame, 3e-4 s after an impulsive
        # 5 mm, 200 Hz start: det - 1 up to 1.06e-3 with the consistent projection, 8.8e-4
        # with the compact one; the bound leaves a margin over both)
        b = vtk_to_numpy(cd.GetArray("B_rubber")).reshape(-1, 3, 3)
        assert np.allclose(b, np.transpose(b, (0, 2, 1)))
        pure = frac["rubber"] > 1 - 1e-12
        assert pure.sum() > 100
        det = np.linalg.det(b[pure])
        assert det.min() > 1 - 1e-12 and det.max() < 1 + 2e-3, (det.min(), det.max())
        vm = vtk_to_numpy(cd.GetArray("von_mises"))
        assert np.all(np.isfinite(vm)) and np.all(vm >= 0)
        if t > 0:
            assert vm.max() > 0


def test_vtk_map_displacement(tmp_path):
    """With a reference map the series carries the map's displacement u = x - xi at the
    points: deep in the shaft (more than the extension's band of two cells) it is the
    shaft's displacement since the start, A sin(w t) along x, deep in the housing 0, and
    without a map the array is absent."""
    amp, freq, end, n = 5e-3, 200.0, 6e-4, 32
    h = 0.064 / n
    p = subprocess.run([EXE, "run", "annulus-elastic", "--set", f"grid.cells={n}", "--set", f"time.end={end}",
                        "--set", "drive.ramp_periods=0", "--set", f"drive.amplitude={amp}",
                        "--set", 'solver.strain="reference-map"', "--vtk", "100", "--quiet",
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    sets = ET.parse(tmp_path / "vtk" / "annulus-elastic.pvd").getroot().findall("./Collection/DataSet")
    assert len(sets) >= 3
    for d in sets:
        t = float(d.get("timestep"))
        r = vtk.vtkXMLImageDataReader()
        r.SetFileName(str(tmp_path / "vtk" / d.get("file")))
        r.Update()
        img = r.GetOutput()
        u = vtk_to_numpy(img.GetPointData().GetArray("map_displacement"))
        ox, oy, _ = img.GetOrigin()
        ii, jj = np.meshgrid(np.arange(n + 1), np.arange(n + 1))
        x, y = ox + h * ii.ravel(), oy + h * jj.ravel()
        xs = amp * np.sin(2 * np.pi * freq * t)
        deep_shaft = np.hypot(x - xs, y) < 0.010 - 2.5 * h
        deep_housing = np.hypot(x, y) > 0.030 + 2.5 * h
        assert deep_shaft.sum() > 5 and deep_housing.sum() > 50
        assert np.allclose(u[deep_shaft, 0], xs, rtol=0, atol=1e-15)
        assert np.all(u[deep_shaft, 1:] == 0.0)
        assert np.all(u[deep_housing] == 0.0)
    p = subprocess.run([EXE, "run", "annulus-elastic", "--set", f"grid.cells={n}", "--set", "time.end=1e-5",
                        "--vtk", "100", "--quiet", "--out", str(tmp_path / "b")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    r = vtk.vtkXMLImageDataReader()
    last = ET.parse(tmp_path / "b" / "vtk" / "annulus-elastic.pvd").getroot().findall("./Collection/DataSet")[-1]
    r.SetFileName(str(tmp_path / "b" / "vtk" / last.get("file")))
    r.Update()
    assert r.GetOutput().GetPointData().GetArray("map_displacement") is None
