"""A quarter car over a road bump with the bush FMU as the body-wheel connection.

    body (m_b) --[ bush FMU: shaft on the wheel, housing in the body ]-- wheel (m_w)
    wheel --[ tyre spring k_t ]-- road bump

The bush is `annulus-elastic` with a road-vehicle rubber (G = 1 MPa, 50 mm long,
K = 2.1e6 N/m), so the car's two modes are near 4 Hz (body and wheel together on the tyre)
and 41 Hz (body against wheel through the bush). The master is a Gauss-Seidel loop in
fmpy: the masses move first by velocity Verlet's position update (with the forces at
t_n), the bush steps from t_n with the relative displacement and its rate (input
derivative) and returns its force at t_n + h, and the velocities are updated with the mean
of the forces at t_n and t_n + h. The same car with an ideal spring of the bush's exact
static stiffness in place of the FMU, integrated by the same scheme (its force taken at the
new positions), is drawn beside it.

    .venv/bin/python examples/quarter_car.py [--fmu target/fmu/EulerBush.fmu] [--out out/quarter-car]

writes quarter_car.csv and quarter_car.png (body and wheel motion, bush deflection and
force).
"""
import argparse
import math
import os

import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))

M_BODY, M_WHEEL, K_TYRE = 250.0, 40.0, 2.0e5
G, AXIAL, A_SHAFT, B_HOUSING = 1.0e6, 0.05, 0.010, 0.030


def bush_static_k():
    """Bonded incompressible plane-strain annulus (REFERENCE.md): 4 pi G L / (ln(b/a) - (b^2-a^2)/(b^2+a^2))."""
    a, b = A_SHAFT, B_HOUSING
    return 4 * math.pi * G * AXIAL / (math.log(b / a) - (b * b - a * a) / (b * b + a * a))


def road(t, t0=0.02, length=0.04, height=0.01):
    """A half-sine bump `height` high lasting `length` seconds from t0."""
    if t0 <= t <= t0 + length:
        return height * math.sin(math.pi * (t - t0) / length)
    return 0.0


def simulate(bush_step, stop, h):
    """The quarter car by velocity Verlet. `bush_step(t, h, rel, relv, rel_new)` steps the
    bush from t with the relative displacement and velocity (wheel - body) there and
    returns its force on the wheel at t + h (`rel_new` is the relative displacement at
    t + h, which an ideal spring may use and the FMU does not need)."""
    n = int(round(stop / h))
    out = np.zeros((n + 1, 7))
    xb = vb = xw = vw = 0.0
    f = 0.0                                   # the bush's force on the wheel at t_n
    ft = 0.0                                  # the tyre's
    for i in range(n):
        t = i * h
        rel, relv = xw - xb, vw - vb
        # positions with the forces at t_n
        xw_new = xw + h * vw + 0.5 * h * h * (f + ft) / M_WHEEL
        xb_new = xb + h * vb + 0.5 * h * h * (-f) / M_BODY
        # the bush from t_n to t_n + h, the tyre at the new position
        f_new = bush_step(t, h, rel, relv, xw_new - xb_new)
        ft_new = K_TYRE * (road(t + h) - xw_new)
        vw += 0.5 * h * (f + ft + f_new + ft_new) / M_WHEEL
        vb += 0.5 * h * (-f - f_new) / M_BODY
        xw, xb, f, ft = xw_new, xb_new, f_new, ft_new
        out[i + 1] = [t + h, xb, xw, road(t + h), xw - xb, f, ft]
    return out


def fmu_bush(fmu, cells):
    """The bush FMU (annulus-elastic with G and the axial length above) as a `bush_step`."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bush")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.setString([vr["scene"]], ["annulus-elastic"])
    s.setInteger([vr["grid.cells"]], [cells])
    s.setReal([vr["materials.rubber.shear_modulus"], vr["axial_length"]], [G, AXIAL])
    s.enterInitializationMode()
    s.exitInitializationMode()

    def step(t, h, rel, relv, _rel_new):
        s.setReal([vr["shaft.x"]], [rel])
        s.setRealInputDerivatives([vr["shaft.x"]], [1], [relv])
        s.doStep(t, h)
        return s.getReal([vr["force.x"]])[0]

    return s, step


def run(fmu, stop=0.3, h=2e-4, cells=24):
    """The quarter car with the bush FMU, and with an ideal spring of the bush's exact
    static stiffness (force at t + h = -K times the relative displacement there)."""
    k = bush_static_k()
    s, step = fmu_bush(fmu, cells)
    co = simulate(step, stop, h)
    s.terminate()
    s.freeInstance()
    kv = simulate(lambda t, h_, rel, relv, rel_new: -k * rel_new, stop, h)
    return co, kv, k


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu", default=os.path.join(ROOT, "target", "fmu", "EulerBush.fmu"))
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "quarter-car"))
    ap.add_argument("--stop", type=float, default=0.3)
    ap.add_argument("--cells", type=int, default=24)
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    co, kv, k = run(a.fmu, a.stop, cells=a.cells)
    np.savetxt(os.path.join(a.out, "quarter_car.csv"), np.hstack([co, kv[:, 1:3]]), delimiter=",",
               header="time_s,body_m,wheel_m,road_m,bush_deflection_m,bush_force_on_wheel_N,tyre_force_N,"
                      "body_kelvin_voigt_m,wheel_kelvin_voigt_m", comments="")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    t = co[:, 0] * 1e3
    ax[0].plot(t, co[:, 3] * 1e3, "k:", label="road")
    ax[0].plot(t, co[:, 1] * 1e3, label="body (bush FMU)")
    ax[0].plot(t, co[:, 2] * 1e3, label="wheel (bush FMU)")
    ax[0].plot(t, kv[:, 1] * 1e3, "--", label="body (ideal spring, static K)")
    ax[0].plot(t, kv[:, 2] * 1e3, "--", label="wheel (ideal spring, static K)")
    ax[0].set_ylabel("displacement (mm)")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, co[:, 4] * 1e3, label="bush FMU")
    ax[1].plot(t, (kv[:, 2] - kv[:, 1]) * 1e3, "--", label="ideal spring")
    ax[1].set_ylabel("bush deflection (mm)")
    ax[1].legend(fontsize=8)
    ax[2].plot(t, co[:, 5], label="bush force on the wheel")
    ax[2].plot(t, co[:, 6], label="tyre force")
    ax[2].set_ylabel("force (N)")
    ax[2].set_xlabel("time (ms)")
    ax[2].legend(fontsize=8)
    fig.suptitle(f"quarter car over a 10 mm bump; bush FMU (annulus, G = 1 MPa, K_static = {k:.3e} N/m)")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "quarter_car.png"), dpi=110)
    print("wrote", os.path.join(a.out, "quarter_car.csv"), "and quarter_car.png")


if __name__ == "__main__":
    main()
