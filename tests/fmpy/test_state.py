"""Reset, FMU states, several instances, threads, repeated load and unload."""
import threading

from conftest import run_snippet


def check(code):
    rc, out, err = run_snippet(code)
    assert rc == 0, f"rc {rc}\n{out}\n{err}"
    assert out.strip().splitlines()[-1].startswith("OK"), out + err
    return out


DRIVE = """
def drive(s, t0, n, h=2e-5):
    out = []
    t = t0
    for i in range(n):
        s.setReal([0], [1e-4 * math.sin(2 * math.pi * 200 * t)])
        s.doStep(t, h)
        t += h
        out.append(tuple(s.getReal([2, 3, 4])))
    return t, out
"""


def test_state_get_set_replays_bit_identically():
    check(DRIVE + """
s = started()
t, _ = drive(s, 0.0, 20)
st = s.getFMUstate()
t1, a = drive(s, t, 30)
s.setFMUstate(st)
t2, b = drive(s, t, 30)
assert a == b, (a[:3], b[:3])
s.freeFMUstate(st)
print("OK")
""")


def test_serialized_state_replays_bit_identically_in_another_instance():
    check(DRIVE + """
s = started("one")
t, _ = drive(s, 0.0, 20)
st = s.getFMUstate()
blob = bytes(s.serializeFMUstate(st))
assert blob[:8] == b"EBFMUST\\0"
t1, a = drive(s, t, 30)
other = started("two")
st2 = other.deSerializeFMUstate(blob)
other.setFMUstate(st2)
t2, b = drive(other, t, 30)
assert a == b
print("OK", len(blob))
""")


def test_reset_and_rerun_is_identical():
    check(DRIVE + """
s = started()
_, a = drive(s, 0.0, 25)
s.reset()
s.setupExperiment(startTime=0.0)
s.setInteger([0], [24])
s.enterInitializationMode(); s.exitInitializationMode()
_, b = drive(s, 0.0, 25)
assert a == b
# after reset the parameters are back at their start values: a run without setting
# grid.cells uses the default scene's 64 cells, not the 24 set before
s.reset()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
assert s.getInteger([0])[0] == 64
s.exitInitializationMode()
print("OK")
""")


def test_two_instances_are_independent():
    check(DRIVE + """
a = started("a"); b = started("b", cells=32)
ta, fa = drive(a, 0.0, 20)
tb, fb = drive(b, 0.0, 20)
# interleaved stepping gives the same as stepping alone
c = started("c")
tc, fc = drive(c, 0.0, 10)
d = started("d", cells=32)
td, fd = drive(d, 0.0, 10)
tc, fc2 = drive(c, tc, 10)
assert fa == fc + fc2
assert fa != fb
print("OK")
""")


def test_results_do_not_depend_on_the_instance_threads():
    check(DRIVE + """
def with_threads(n):
    s = slave("t%d" % n); s.instantiate(); s.setupExperiment(startTime=0.0)
    # 160 cells: large enough for the kernels to split into parallel chunks
    s.setInteger([0, 2], [160, n]); s.enterInitializationMode(); s.exitInitializationMode()
    return drive(s, 0.0, 4, h=5e-6)[1]
assert with_threads(1) == with_threads(2) == with_threads(3)
print("OK")
""")


def test_created_on_one_thread_stepped_on_another():
    check(DRIVE + """
import threading
s = started("threaded")
box = {}
def work():
    box["r"] = drive(s, 0.0, 15)
th = threading.Thread(target=work); th.start(); th.join()
ref = started("ref")
assert box["r"][1] == drive(ref, 0.0, 15)[1]
print("OK")
""")


def test_repeated_load_and_unload():
    check(DRIVE + """
first = None
for i in range(8):
    # the library is unloaded after each fmi2FreeInstance (fmpy closes it); with two
    # threads the instance's pool must have stopped by then
    s = started("cycle%d" % i, threads=1 + i % 2)
    _, f = drive(s, 0.0, 3)
    s.terminate()
    s.freeInstance()
    first = first or f
    assert f == first
print("OK")
""")


def test_no_one_step_delay_with_or_without_input_derivatives():
    """With input derivatives the shaft follows the master's polynomial; without them it
    follows the rate reconstructed from the last two inputs. Either way the force at a
    communication point pairs with the input there, and the fitted C stays far from the
    C = -K h of a one-step delay F(t) = -K x(t - h) (what the FMU gave before the
    reconstruction)."""
    out = check("""
import numpy as np
A, W, h = 1e-4, 2 * math.pi * 200, 2e-5
def run(deriv):
    s = started("d%d" % deriv)
    t = 0.0; rows = []
    for i in range(500):
        x = A * math.sin(W * t); v = A * W * math.cos(W * t)
        s.setReal([0], [x])
        if deriv:
            s.setRealInputDerivatives([0, 0], [1, 2], [v, -A * W * W * math.sin(W * t)])
        s.doStep(t, h); t += h
        rows.append((t, A * math.sin(W * t), A * W * math.cos(W * t), s.getReal([2])[0]))
    r = np.array(rows); m = r[:, 0] > 5e-3
    k, c = np.linalg.lstsq(r[m][:, 1:3], -r[m][:, 3], rcond=None)[0]
    return k, c
kd, cd = run(True)
k0, c0 = run(False)
print("K C with", kd, cd, "without", k0, c0)
assert abs(kd / k0 - 1) < 0.05
assert abs(c0) < 0.2 * k0 * h, (c0, -k0 * h)
assert abs(cd) < 0.2 * k0 * h, (cd, k0 * h)
print("OK")
""")
    print(out)
