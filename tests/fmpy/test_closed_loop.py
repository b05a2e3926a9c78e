"""The bush FMU in a closed loop (closed_loop.py): a mass on annulus-elastic at 32 cells,
50 mm long, tuned to 200 Hz by the open-loop K, kicked from rest and left to ring for 20
periods under a Jacobi and a Gauss-Seidel master, with and without input derivatives,
at h = 10 us and 50 us.

What the coupling must not do is add or remove energy: the amplitude after 20 periods
must be what the bush's own loss factor eta (from the open-loop C) explains,
exp(-pi eta 20), within 3 % (and inside the issue's x0.85 to x1.02 band), and the
frequency that of the open-loop K within 2 %. Without input derivatives the FMU
reconstructs the input's rate from the last inputs; with the one-step lag it had before,
the Jacobi master here grew the amplitude by x1.9 (10 us) and x6.9 (50 us)."""
import json
import math
import os
import subprocess
from multiprocessing import Pool

from conftest import ROOT
import closed_loop as cl

EXE = os.path.join(ROOT, "target", "release", "eulerbush")
F0, PERIODS = 200.0, 20


def open_loop(tmp_path):
    p = subprocess.run([EXE, "run", "annulus-elastic", "--set", "grid.cells=32", "--set", "axial_length=0.05",
                        "--quiet", "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    s = json.load(open(tmp_path / "summary.json"))
    return s["K_N_per_m"], s["C_Ns_per_m"]


def test_a_mass_on_the_bush_neither_gains_nor_loses_energy_through_the_coupling(fmu_path, tmp_path):
    k, c = open_loop(tmp_path)
    w = 2 * math.pi * F0
    eta = c * w / k
    expected = math.exp(-math.pi * eta * PERIODS)
    m = k / w ** 2
    v0 = w * 1e-4
    cases = [(fmu_path, ms, d, h, m, v0, PERIODS, F0) for ms in ["jacobi", "gauss-seidel"]
             for d in [False, True] for h in [1e-5, 5e-5]]
    with Pool(2) as p:
        results = p.map(cl.run_case, cases)
    bad = []
    for r in results:
        ok = (abs(r["freq"] / F0 - 1) < 0.02
              and abs(r["growth"] / expected - 1) < 0.03
              and 0.85 <= r["growth"] <= 1.02
              # the tangent stiffness the master can couple implicitly with: the open-loop K
              and abs(-r["tangent"] / k - 1) < 0.05)
        if not ok:
            bad.append(r)
    assert not bad, (bad, dict(k=k, c=c, eta=eta, expected=expected), results)


def test_quarter_car_example(fmu_path, tmp_path):
    """examples/quarter_car.py over its bump (0.1 s of it here): the bush FMU's deflection
    follows that of a spring with the bush's exact static stiffness (24 cells: K within
    10 %, so the peak deflection within 10 %), and both files are written."""
    import numpy as np
    p = subprocess.run([os.path.join(ROOT, ".venv", "bin", "python"), os.path.join(ROOT, "examples", "quarter_car.py"),
                        "--fmu", fmu_path, "--out", str(tmp_path), "--stop", "0.1"],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    d = np.genfromtxt(tmp_path / "quarter_car.csv", delimiter=",", names=True)
    fmu_defl = d["bush_deflection_m"]
    spring_defl = d["wheel_kelvin_voigt_m"] - d["body_kelvin_voigt_m"]
    assert np.all(np.isfinite(fmu_defl))
    peak_f, peak_s = np.max(np.abs(fmu_defl)), np.max(np.abs(spring_defl))
    assert abs(peak_f / peak_s - 1) < 0.10, (peak_f, peak_s)
    assert (tmp_path / "quarter_car.png").stat().st_size > 10000


def test_the_same_loop_through_libcosim(fmu_path, tmp_path):
    """The Jacobi loop with libcosim stepping the bush FMU (closed_loop.py), h = 50 us, no
    input derivatives (libcosim's override sets values only): the same frequency and decay
    bounds as under fmpy."""
    k, c = open_loop(tmp_path)
    w = 2 * math.pi * F0
    expected = math.exp(-math.pi * (c * w / k) * PERIODS)
    t, x = cl.mass_on_bush_libcosim(fmu_path, 5e-5, k / w ** 2, w * 1e-4, PERIODS, F0)
    freq, growth = cl.frequency_and_growth(t, x, F0)
    assert abs(freq / F0 - 1) < 0.02, freq
    assert abs(growth / expected - 1) < 0.03 and 0.85 <= growth <= 1.02, (growth, expected)
