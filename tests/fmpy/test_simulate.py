"""Simulation through fmpy: K against the exact solution, step and ramp inputs, odd
output intervals."""
import numpy as np
import fmpy

from conftest import exact_annulus_k

F, A = 200.0, 1e-4
W = 2 * np.pi * F


def sine_input(stop):
    t = np.linspace(0, stop, 4001)
    return np.array(list(zip(t, A * np.sin(W * t))), dtype=[("time", float), ("shaft.x", float)])


def fit_kc(t, x, v, f, t0):
    m = t >= t0
    k, c = np.linalg.lstsq(np.vstack([x[m], v[m]]).T, -f[m], rcond=None)[0]
    return k, c


def test_sinusoidal_input_gives_the_exact_stiffness(fmu_path):
    """annulus-elastic at 64 cells through simulate_fmu: K within 8 % of the exact
    plane-strain value (4.2070e9 N/m per m), and every communication step of 10 us cut
    into equal core steps (more than one: the stable step is 1.5 us) that end on it."""
    stop = 2 / F
    r = fmpy.simulate_fmu(fmu_path, start_time=0, stop_time=stop, step_size=1e-5, output_interval=1e-5,
                          input=sine_input(stop), start_values={"grid.cells": 64},
                          output=["force.x", "shaft.x", "solver.substeps", "solver.time_step"])
    t = r["time"]
    x = A * np.sin(W * t)
    v = A * W * np.cos(W * t)
    k, c = fit_kc(t, x, v, r["force.x"], 1 / F)
    ke = exact_annulus_k()
    assert abs(k / ke - 1) < 0.08, (k, ke)
    assert np.all(np.isfinite(r["force.x"]))
    # each communication step is cut into equal core steps that land on its end exactly
    n, dt = r["solver.substeps"][1:], r["solver.time_step"][1:]
    assert np.all(n >= 2) and np.allclose(n * dt, 1e-5, rtol=1e-9, atol=0), (n[:5], dt[:5])


def step_or_ramp(fmu_path, signal, stop):
    return fmpy.simulate_fmu(fmu_path, start_time=0, stop_time=stop, step_size=2e-5, output_interval=2e-5,
                             input=signal, start_values={"grid.cells": 24},
                             output=["force.x", "shaft.x", "solver.substeps", "solver.time_step"])


def test_ramp_input_tracks_the_static_stiffness(fmu_path):
    """A slow ramp (0 -> 20 um over 4 ms, far below the annulus' first resonance) loads
    the bush quasi-statically: F = -K x with K within 8 % of the exact static stiffness."""
    stop = 4e-3
    t = np.array([0.0, stop])
    sig = np.array(list(zip(t, [0.0, 2e-5])), dtype=[("time", float), ("shaft.x", float)])
    r = step_or_ramp(fmu_path, sig, stop)
    m = r["time"] > 1e-3
    k = -np.sum(r["force.x"][m] * r["shaft.x"][m]) / np.sum(r["shaft.x"][m] ** 2)
    ks = 4 * np.pi * 1e8 / (np.log(3) - 0.8)
    assert abs(k / ks - 1) < 0.08, (k, ks)


def test_step_input_stays_bounded_and_finite(fmu_path):
    """A 10 um jump at t = 1 ms: the FMU spreads it over one communication step (a finite
    velocity), the core takes more sub-steps while the shaft moves fast, and the bush rings
    around the static force -K x (mean within 15 %) without blowing up."""
    stop = 4e-3
    t = np.array([0.0, 1e-3, 1e-3, stop])
    sig = np.array(list(zip(t, [0.0, 0.0, 1e-5, 1e-5])), dtype=[("time", float), ("shaft.x", float)])
    r = step_or_ramp(fmu_path, sig, stop)
    f = r["force.x"]
    assert np.all(np.isfinite(f))
    ks = 4 * np.pi * 1e8 / (np.log(3) - 0.8)
    late = r["time"] > 2e-3
    mean = np.mean(f[late])
    assert abs(mean / (-ks * 1e-5) - 1) < 0.15, (mean, -ks * 1e-5)
    assert np.max(np.abs(f)) < 4 * ks * 1e-5
    before = r["time"] < 0.99e-3
    assert np.max(np.abs(f[before])) < 1e-6 * ks * 1e-5


def test_odd_output_intervals(fmu_path):
    """Communication steps that do not divide the stop time and vary: the FMU reaches each
    communication point exactly and the force agrees with a run on a regular grid. The
    input A (1 - cos w t) starts at rest, so that the comparison is of the input's
    reconstruction, not of the ringing an impulsive start leaves in the rubber. (With a
    reconstruction that lags one step, the two runs differed by K A w (h1 - h2), 10 times
    the bound below.)"""
    stop = 1e-3
    t = np.linspace(0, stop, 4001)
    sig = np.array(list(zip(t, A * (1 - np.cos(W * t)))), dtype=[("time", float), ("shaft.x", float)])
    r1 = fmpy.simulate_fmu(fmu_path, start_time=0, stop_time=stop, output_interval=3.7e-5,
                           input=sig, start_values={"grid.cells": 24}, output=["force.x"])
    assert abs(r1["time"][-1] - stop) < 1e-12
    assert np.all(np.diff(r1["time"]) > 0)
    r2 = fmpy.simulate_fmu(fmu_path, start_time=0, stop_time=stop, output_interval=1e-5,
                           input=sig, start_values={"grid.cells": 24}, output=["force.x"])
    f2 = np.interp(r1["time"], r2["time"], r2["force.x"])
    scale = np.max(np.abs(r2["force.x"]))
    # the input's reconstruction from the last two inputs is second order: its error
    # x'' h^2 ~ A (w h)^2 at the coarser interval, through K, sets the scale of the
    # difference; the force's own linear extrapolation to the communication point and the
    # short last step add errors of the same order (1.8 times that scale was measured)
    bound = 4.2e9 * A * (W * 3.7e-5) ** 2 * 2.5
    assert np.max(np.abs(r1["force.x"] - f2)[r1["time"] > 2e-4]) < bound, (scale, bound)
