"""A second, independent master: libcosimpy (libcosim, Open Simulation Platform) runs two
instances with mirrored inputs, and their forces mirror."""
import math

from conftest import VR


def test_libcosim_two_instances_mirror(fmu_path):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    h = 2e-5
    ex = CosimExecution.from_step_size(step_size=int(h * 1e9))
    ia = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu_path, instance_name="plus"))
    ib = ex.add_local_slave(CosimLocalSlave(fmu_path=fmu_path, instance_name="minus"))
    for i in (ia, ib):
        ex.integer_initial_value(i, VR["grid.cells"], 24)
    man = CosimManipulator.create_override()
    ex.add_manipulator(man)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    fa, fb, peak = [], [], 0.0
    for n in range(200):
        t = n * h
        x = 1e-4 * math.sin(2 * math.pi * 200 * t)
        man.slave_real_values(ia, [VR["shaft.x"]], [x])
        man.slave_real_values(ib, [VR["shaft.x"]], [-x])
        assert ex.step()
        a = obs.last_real_values(ia, [VR["force.x"], VR["force.y"]])
        b = obs.last_real_values(ib, [VR["force.x"], VR["force.y"]])
        fa.append(a)
        fb.append(b)
        peak = max(peak, abs(a[0]))
    assert peak > 1e4
    for a, b in zip(fa, fb):
        assert abs(a[0] + b[0]) <= 1e-6 * peak, (a, b)
        assert abs(a[1] - b[1]) <= 1e-6 * peak, (a, b)
