"""Shared helpers for the FMU tests: where the FMU is, and running a snippet in its own
process (so that a crash of the FMU fails one test instead of the whole run)."""
import os
import subprocess
import sys
import textwrap

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
FMU = os.environ.get("EULERBUSH_FMU", os.path.join(ROOT, "target", "fmu", "EulerBush.fmu"))

VR = {"shaft.x": 0, "shaft.y": 1, "force.x": 2, "force.y": 3, "solver.time_step": 4,
      "solver.div_max": 5, "axial_length": 6, "grid.cells": 0, "solver.substeps": 1, "solver.threads": 2,
      "scene": 0}


@pytest.fixture(scope="session")
def fmu_path():
    if not os.path.isfile(FMU):
        pytest.fail(f"{FMU} not found: build it with `cargo build --release && "
                    f"target/release/eulerbush fmu --out target/fmu` (scripts/test.sh does)")
    return FMU


PRELUDE = """
import sys, math
import numpy as np
from fmpy import read_model_description, extract
from fmpy.fmi2 import FMU2Slave
FMU = %r
md = read_model_description(FMU)
unzipdir = extract(FMU)
def slave(name="inst", cells=24, **kw):
    s = FMU2Slave(guid=kw.pop("guid", md.guid), unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name, **kw)
    return s
def started(name="inst", cells=24, scene=None, threads=1):
    s = slave(name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    if scene is not None:
        s.setString([0], [scene])
    s.setInteger([0, 2], [cells, threads])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s
"""


def run_snippet(code, timeout=300):
    """Runs `code` (after PRELUDE) in a fresh Python process; returns (returncode, stdout, stderr)."""
    src = PRELUDE % FMU + textwrap.dedent(code)
    p = subprocess.run([sys.executable, "-c", src], capture_output=True, text=True, timeout=timeout)
    return p.returncode, p.stdout, p.stderr


def exact_annulus_k(g=1e8, rho=1000.0, f=200.0, a=0.01, b=0.03):
    """Plane-strain dynamic stiffness (REFERENCE.md section 1), an implementation separate from
    the Rust one: scipy-free, with the Bessel functions from their series."""
    import cmath
    import math
    w = 2 * math.pi * f
    k = cmath.sqrt(rho * w * w / g)

    def bessel(n, z):
        s, term = 0, (z / 2) ** n / math.factorial(n)
        for m in range(80):
            s += term
            term *= -(z / 2) ** 2 / ((m + 1) * (m + 1 + n))
        return s

    def jnu(nu, z):
        s, term = 0, (z / 2) ** nu / math.gamma(nu + 1)
        for m in range(80):
            s += term
            term *= -(z / 2) ** 2 / ((m + 1) * (m + 1 + nu))
        return s

    def y(n, z, eps=1e-6):
        # Y_n as the limit of (J_nu cos(nu pi) - J_-nu) / sin(nu pi), averaged across n
        def ynu(nu):
            return (jnu(nu, z) * math.cos(nu * math.pi) - jnu(-nu, z)) / math.sin(nu * math.pi)
        return 0.5 * (ynu(n + eps) + ynu(n - eps))

    def basis(r):
        z = k * r
        j1, y1 = bessel(1, z), y(1, z)
        dj1 = bessel(0, z) - j1 / z
        dy1 = y(0, z) - y1 / z
        f = [r, 1 / r, j1, y1]
        df = [1, -1 / r ** 2, k * dj1, k * dy1]
        ddj = -dj1 / z - (1 - 1 / z ** 2) * j1
        ddy = -dy1 / z - (1 - 1 / z ** 2) * y1
        ddf = [0, 2 / r ** 3, k * k * ddj, k * k * ddy]
        return f, df, ddf

    import numpy as np
    fa, dfa, ddfa = basis(a)
    fb, dfb, _ = basis(b)
    m = np.array([fa, dfa, fb, dfb], dtype=complex)
    c = np.linalg.solve(m, np.array([a, 1, 0, 0], dtype=complex))
    fpp = sum(c[i] * ddfa[i] for i in range(4))
    force = math.pi * a * (g * fpp - rho * w * w * (c[0] * a - c[1] / a))
    return (-force).real
