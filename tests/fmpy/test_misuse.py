"""Every misuse answered with an error status and a logged message, never a crash. Each
case runs in its own process so that a crash fails only that case."""
import pytest

from conftest import run_snippet

# Each snippet must print OK at the end; a Python exception or a crash fails the case.
CASES = {
    "wrong_guid": """
s = slave(guid="{00000000-0000-0000-0000-000000000000}")
try:
    s.instantiate()
    print("instantiated")
except Exception as e:
    print("OK", e)
""",
    "model_exchange_request": """
import ctypes
from fmpy.fmi2 import defaultCallbacks
lib = ctypes.CDLL(str(unzipdir) + "/binaries/linux64/EulerBush.so")
lib.fmi2Instantiate.restype = ctypes.c_void_p
p = lib.fmi2Instantiate(b"me", 0, md.guid.encode(), None, ctypes.byref(defaultCallbacks), 0, 0)
assert p is None, p
p = lib.fmi2Instantiate(b"cs", 1, md.guid.encode(), None, ctypes.byref(defaultCallbacks), 0, 0)
assert p is not None
lib.fmi2FreeInstance(ctypes.c_void_p(p))
print("OK")
""",
    "missing_callbacks": """
import ctypes
lib = ctypes.CDLL(str(unzipdir) + "/binaries/linux64/EulerBush.so")
lib.fmi2Instantiate.restype = ctypes.c_void_p
p = lib.fmi2Instantiate(b"x", 1, md.guid.encode(), None, None, 0, 0)
assert p is None, p
print("OK")
""",
    "dostep_before_init": """
s = slave(); s.instantiate()
try:
    s.doStep(0.0, 1e-5); print("stepped")
except Exception as e:
    print("OK", e)
""",
    "dostep_wrong_time": """
s = started()
s.doStep(0.0, 1e-5)
try:
    s.doStep(0.5, 1e-5); print("stepped")
except Exception as e:
    print("OK", e)
""",
    "dostep_nonpositive_h": """
s = started()
for h in (0.0, -1e-5, float("nan")):
    try:
        s.doStep(0.0, h); print("stepped", h); sys.exit(0)
    except Exception as e:
        pass
s.doStep(0.0, 1e-5)
print("OK")
""",
    "nan_input": """
s = started()
for v in (float("nan"), float("inf")):
    try:
        s.setReal([0], [v]); print("accepted", v); sys.exit(0)
    except Exception:
        pass
s.doStep(0.0, 1e-5)
f = s.getReal([2])[0]
assert math.isfinite(f)
print("OK")
""",
    "unknown_scene_at_set_string": """
s = slave(); s.instantiate()
try:
    s.setString([0], ["no-such-scene"]); print("accepted")
except Exception as e:
    print("OK", e)
""",
    "scene_without_shaft_at_init": """
s = slave(); s.instantiate(); s.setupExperiment(startTime=0)
s.setString([0], ["couette-sandwich"])
try:
    s.enterInitializationMode(); print("initialized")
except Exception as e:
    s.reset()
    s.setInteger([0], [24]); s.enterInitializationMode(); s.exitInitializationMode(); s.doStep(0.0, 1e-5)
    print("OK", e)
""",
    "bad_value_references": """
s = started()
for call in (lambda: s.getReal([99]), lambda: s.setReal([2], [1.0]), lambda: s.getInteger([7]),
             lambda: s.getBoolean([0]), lambda: s.setBoolean([0], [True])):
    try:
        call(); print("accepted"); sys.exit(0)
    except Exception:
        pass
print("OK")
""",
    "parameter_after_init": """
s = started()
for call in (lambda: s.setInteger([0], [32]), lambda: s.setString([0], ["annulus-fluid"]),
             lambda: s.setReal([6], [2.0])):
    try:
        call(); print("accepted"); sys.exit(0)
    except Exception:
        pass
print("OK")
""",
    "invalid_parameter_values": """
s = slave(); s.instantiate(); s.setupExperiment(startTime=0)
try:
    s.setInteger([0], [0]); print("accepted cells=0"); sys.exit(0)
except Exception:
    pass
s.setReal([7], [-5.0])  # negative rubber density: refused at initialization
try:
    s.enterInitializationMode(); print("initialized"); sys.exit(0)
except Exception as e:
    print("OK", e)
""",
    "calls_after_terminate": """
s = started(); s.doStep(0.0, 1e-5); s.terminate()
for call in (lambda: s.doStep(1e-5, 1e-5), lambda: s.setReal([0], [1e-6]), lambda: s.terminate()):
    try:
        call(); print("accepted"); sys.exit(0)
    except Exception:
        pass
assert math.isfinite(s.getReal([2])[0])
s.freeInstance()
print("OK")
""",
    "unsupported_functions": """
import ctypes
s = started()
from fmpy.fmi2 import fmi2ValueReference, fmi2Integer, fmi2Real
for name, call in (
    ("output derivative of order 2", lambda: s.getRealOutputDerivatives([2], [2])),
    ("output derivative of an input", lambda: s.getRealOutputDerivatives([0], [1])),
    ("cancel", lambda: s.fmi2CancelStep(s.component)),
    ("directional derivative of a parameter", lambda: s.getDirectionalDerivative([6], [0], [1.0])),
    ("directional derivative by a parameter", lambda: s.getDirectionalDerivative([2], [6], [1.0])),
):
    try:
        r = call()
        if isinstance(r, int) and r >= 3:
            continue
        print("accepted", name); sys.exit(0)
    except Exception:
        pass
try:
    s.setRealInputDerivatives([0], [3], [1.0]); print("order 3 accepted"); sys.exit(0)
except Exception:
    pass
print("OK")
""",
    "unknown_log_category": """
s = slave(); s.instantiate()
try:
    s.setDebugLogging(True, ["logNoSuchThing"]); print("accepted")
except Exception as e:
    s.setDebugLogging(True, ["logEvents"])
    print("OK", e)
""",
    "malformed_serialized_state": """
s = started()
st = s.getFMUstate()
good = bytes(s.serializeFMUstate(st))
# a format version other than the one this FMU writes (the header's u32 at byte 8)
other = (int.from_bytes(good[8:12], "little") + 1).to_bytes(4, "little")
bad = [b"", b"garbage", good[:10], good[:-1], b"XXXXXXX\\0" + good[8:], good[:8] + other + good[12:],
       good + b"\\0"]
for b in bad:
    try:
        s.deSerializeFMUstate(b); print("accepted", len(b)); sys.exit(0)
    except Exception:
        pass
st2 = s.deSerializeFMUstate(good)
s.setFMUstate(st2)
s.freeFMUstate(st); s.freeFMUstate(st2)
print("OK")
""",
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_misuse_is_refused_cleanly(fmu_path, case):
    rc, out, err = run_snippet(CASES[case])
    assert rc == 0, f"process failed (rc {rc}):\n{out}\n{err}"
    assert out.strip().splitlines()[-1].startswith("OK"), out + err


def test_errors_reach_the_logger(fmu_path):
    """The logger receives the formatted message (the FMU calls it with a "%s" format),
    the instance name and the componentEnvironment given at instantiation."""
    rc, out, err = run_snippet("""
from ctypes import byref, c_void_p, cast
from fmpy.fmi2 import (fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, calloc, free)
from fmpy.logging import addLoggerProxy
msgs = []
def logger(env, name, status, category, message):
    msgs.append((env, name.decode(), status, category.decode(), message.decode()))
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(cb))
cb.componentEnvironment = cast(c_void_p(12345), c_void_p)
s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="EulerBush", instanceName="loud")
s.instantiate(callbacks=cb, loggingOn=True)
try:
    s.setString([0], ["no-such-scene %s %d"])
except Exception:
    pass
errs = [m for m in msgs if m[2] == 3]
assert errs, msgs
env, name, status, cat, text = errs[-1]
assert name == "loud", name
assert cat == "logStatusError", cat
assert "no-such-scene %s %d" in text, text
print("OK", env)
""")
    assert rc == 0, out + err
    # the componentEnvironment given at instantiation comes back to the logger
    assert out.strip().splitlines()[-1] == "OK 12345", out
    assert out.strip().splitlines()[-1].startswith("OK"), out + err


def test_solver_failure_rolls_back_and_discards(fmu_path, tmp_path):
    """A core failure inside fmi2DoStep (here a time-step floor above the stable step) rolls
    the step back and returns fmi2Discard; the status functions answer."""
    from conftest import ROOT
    import os
    text = open(os.path.join(ROOT, "src", "scene", "presets", "annulus-elastic.toml")).read()
    text = text.replace("[drive]", "[time]\ndt_floor = 1.0\n\n[drive]")
    scene = tmp_path / "floor.toml"
    scene.write_text(text)
    rc, out, err = run_snippet(f"""
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Discard, fmi2Terminated, fmi2LastSuccessfulTime
s = started(scene={str(scene)!r})
try:
    s.doStep(0.0, 1e-5)
    print("stepped"); sys.exit(0)
except FMICallException as e:
    assert e.status == fmi2Discard, e.status
term = s.getBooleanStatus(fmi2Terminated)
last = s.getRealStatus(fmi2LastSuccessfulTime)
assert term and last == 0.0, (term, last)
assert s.getReal([2])[0] == 0.0
s.terminate()
print("OK")
""")
    assert rc == 0, out + err
    assert out.strip().splitlines()[-1].startswith("OK"), out + err
