"""The smallest suspension co-simulation: a mass on the bush FMU, coupled by a plain fmpy
master. The bush gets the mass's displacement (and, if asked, its velocity as the input
derivative), the mass gets the bush's force; both advance by the communication step h.

Masters:
- ``jacobi``: at t_n the bush gets x_n, the mass gets the bush's force at t_n (the output
  of the last step), then both step to t_n + h.
- ``gauss-seidel``: the bush steps first from t_n with x_n, then the mass steps with the
  bush's forces at t_n and t_n + h.

The mass moves by a scheme that keeps the energy of a linear spring bounded, so that what
grows or decays is the coupling and the bush: symplectic Euler with the force at t_n under
Jacobi (v += h F_n / m, x += h v), velocity Verlet under Gauss-Seidel
(x += h v + h^2 F_n / 2m, v += h (F_n + F_n+1) / 2m). (Symplectic Euler with the force at
t_n + h would not be: it damps by about pi w h per period.)
"""
import math

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

VR_X, VR_F, VR_AXIAL = 0, 2, 6
VR_CELLS = 0


def slave(fmu, cells, axial, scene=None, name="bush"):
    md = read_model_description(fmu)
    unzipdir = extract(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    if scene is not None:
        s.setString([0], [scene])
    s.setInteger([VR_CELLS], [cells])
    s.setReal([VR_AXIAL], [axial])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def mass_on_bush(fmu, master, derivs, h, mass, v0, periods, f0, cells=32, axial=0.05):
    """Runs the loop from x = 0, v = v0 (a kick: the bush starts undeformed) for
    `periods` periods of f0. Returns (t, x, v, F, tangent) with the bush's tangent
    stiffness d force.x / d shaft.x (fmi2GetDirectionalDerivative) at the end."""
    s = slave(fmu, cells, axial)
    n = int(round(periods / f0 / h))
    t = np.zeros(n + 1)
    xs = np.zeros(n + 1)
    vs = np.zeros(n + 1)
    fs = np.zeros(n + 1)
    x, v, tn = 0.0, v0, 0.0
    xs[0], vs[0] = x, v
    if master not in ("jacobi", "gauss-seidel"):
        raise ValueError(master)
    for i in range(n):
        s.setReal([VR_X], [x])
        if derivs:
            s.setRealInputDerivatives([VR_X], [1], [v])
        f0 = s.getReal([VR_F])[0]
        s.doStep(tn, h)
        if master == "jacobi":
            f = f0
            v += h * f0 / mass
            x += h * v
        else:
            f = s.getReal([VR_F])[0]
            x += h * v + 0.5 * h * h * f0 / mass
            v += 0.5 * h * (f0 + f) / mass
        tn = (i + 1) * h
        t[i + 1], xs[i + 1], vs[i + 1], fs[i + 1] = tn, x, v, f
    tangent = s.getDirectionalDerivative([VR_F], [VR_X], [1.0])[0]
    s.terminate()
    s.freeInstance()
    return t, xs, vs, fs, tangent


def frequency_and_growth(t, x, f0):
    """Mean frequency from the upward zero crossings (linearly interpolated) and the ratio
    of the peak |x| over the last period to that over the first."""
    up = np.where((x[:-1] < 0) & (x[1:] >= 0))[0]
    tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    freq = (len(tc) - 1) / (tc[-1] - tc[0])
    p = 1 / f0
    first = np.max(np.abs(x[t <= p]))
    last = np.max(np.abs(x[t >= t[-1] - p]))
    return freq, last / first


def run_case(args):
    """One case for a process pool: (fmu, master, derivs, h, mass, v0, periods, f0)."""
    fmu, master, derivs, h, mass, v0, periods, f0 = args
    t, x, v, f, tangent = mass_on_bush(fmu, master, derivs, h, mass, v0, periods, f0)
    freq, growth = frequency_and_growth(t, x, f0)
    return dict(master=master, derivs=derivs, h=h, freq=freq, growth=growth, tangent=tangent)


if __name__ == "__main__":
    import sys
    from multiprocessing import Pool
    fmu, k = sys.argv[1], float(sys.argv[2])
    f0 = 200.0
    m = k / (2 * math.pi * f0) ** 2
    v0 = 2 * math.pi * f0 * 1e-4
    cases = [(fmu, ms, d, h, m, v0, 20, f0) for ms in ["jacobi", "gauss-seidel"] for d in [False, True]
             for h in [1e-5, 5e-5]]
    with Pool(2) as p:
        for r in p.map(run_case, cases):
            print(r)


def mass_on_bush_libcosim(fmu, h, mass, v0, periods, f0, cells=32, axial=0.05):
    """The Jacobi loop of `mass_on_bush` with libcosim (libcosimpy) stepping the FMU: the
    mass's displacement goes in through an override manipulator, the force comes back
    through a last-value observer."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu, instance_name="bush"))
    ex.integer_initial_value(i, VR_CELLS, cells)
    ex.real_initial_value(i, VR_AXIAL, axial)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    n = int(round(periods / f0 / h))
    t = np.zeros(n + 1)
    xs = np.zeros(n + 1)
    x, v, f = 0.0, v0, 0.0
    for k in range(n):
        man.slave_real_values(i, [VR_X], [x])
        if k > 0:
            f = obs.last_real_values(i, [VR_F])[0]
        if not ex.step():
            raise RuntimeError(f"libcosim step {k} failed")
        v += h * f / mass
        x += h * v
        t[k + 1], xs[k + 1] = (k + 1) * h, x
    return t, xs
