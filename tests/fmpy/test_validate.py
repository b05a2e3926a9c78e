"""The FMU is accepted by fmpy's validator and by fmu-manipulation-toolbox's checker, and
its modelDescription.xml is the committed one."""
import os
import shutil
import subprocess
import sys
import zipfile

import numpy as np

from conftest import ROOT


def test_fmpy_validate_reports_nothing(fmu_path):
    from fmpy.validation import validate_fmu
    problems = validate_fmu(fmu_path)
    assert problems == [], problems


def test_fmutool_check_reports_nothing(fmu_path):
    exe = shutil.which("fmutool") or os.path.join(os.path.dirname(sys.executable), "fmutool")
    p = subprocess.run([exe, "-input", fmu_path, "-check"], capture_output=True, text=True, timeout=120)
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    assert "seems to be compliant with FMI-2.0" in out, out
    assert "No semantic error" in out, out
    assert "ERROR" not in out.upper().replace("NO SEMANTIC ERROR", ""), out


def test_packed_contents(fmu_path):
    with zipfile.ZipFile(fmu_path) as z:
        names = set(z.namelist())
        md = z.read("modelDescription.xml").decode()
        doc = z.read("documentation/index.html").decode()
    for n in ["modelDescription.xml", "binaries/linux64/EulerBush.so", "documentation/index.html",
              "resources/annulus-elastic.toml", "resources/annulus-fluid.toml"]:
        assert n in names, names
    with open(os.path.join(ROOT, "modelDescription", "modelDescription.xml")) as f:
        assert f.read() == md, "packed modelDescription.xml differs from the committed one"
    for v in ["shaft.x", "shaft.y", "force.x", "force.y", "grid.cells", "scene"]:
        assert f"<code>{v}</code>" in doc


def test_exports_every_fmi2_cs_function(fmu_path):
    import ctypes
    from fmpy import extract
    d = extract(fmu_path)
    lib = ctypes.CDLL(os.path.join(d, "binaries", "linux64", "EulerBush.so"))
    common = ["GetTypesPlatform", "GetVersion", "SetDebugLogging", "Instantiate", "FreeInstance",
              "SetupExperiment", "EnterInitializationMode", "ExitInitializationMode", "Terminate",
              "Reset", "GetReal", "GetInteger", "GetBoolean", "GetString", "SetReal", "SetInteger",
              "SetBoolean", "SetString", "GetFMUstate", "SetFMUstate", "FreeFMUstate",
              "SerializedFMUstateSize", "SerializeFMUstate", "DeSerializeFMUstate",
              "GetDirectionalDerivative"]
    cs = ["SetRealInputDerivatives", "GetRealOutputDerivatives", "DoStep", "CancelStep", "GetStatus",
          "GetRealStatus", "GetIntegerStatus", "GetBooleanStatus", "GetStringStatus"]
    assert len(common) + len(cs) == 34
    for f in common + cs:
        assert hasattr(lib, "fmi2" + f), f
    lib.fmi2GetVersion.restype = ctypes.c_char_p
    lib.fmi2GetTypesPlatform.restype = ctypes.c_char_p
    assert lib.fmi2GetVersion() == b"2.0"
    assert lib.fmi2GetTypesPlatform() == b"default"


def test_standalone_fmu_for_one_scene(tmp_path):
    """`eulerbush fmu --scene FILE` packs that scene as the default: its values are the start
    values, the presets it does not use are left out, and it validates and runs."""
    import fmpy
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu
    text = open(os.path.join(ROOT, "src", "scene", "presets", "annulus-fluid.toml")).read()
    text = text.replace("viscosity = 100.0", "viscosity = 50.0").replace("cells = 48", "cells = 20")
    scene = tmp_path / "my-bush.toml"
    scene.write_text(text)
    exe = os.path.join(ROOT, "target", "release", "eulerbush")
    p = subprocess.run([exe, "fmu", "--scene", str(scene), "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    fmu = str(tmp_path / "EulerBush.fmu")
    assert validate_fmu(fmu) == []
    with zipfile.ZipFile(fmu) as z:
        res = [n for n in z.namelist() if n.startswith("resources/")]
    assert res == ["resources/default_scene.toml"], res
    md = read_model_description(fmu)
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["materials.fluid.viscosity"]) == 50.0
    assert int(start["grid.cells"]) == 20
    assert start["scene"] == "default_scene.toml"
    # the shaft pushed at a steady 5 mm/s through the viscous fluid: the bush resists,
    # F = -C v with C proportional to the viscosity (the same push at mu = 100, the
    # preset's, resists twice as hard)
    sig = np.array([(0.0, 0.0), (2e-3, 1e-5)], dtype=[("time", float), ("shaft.x", float)])
    r = fmpy.simulate_fmu(fmu, stop_time=2e-3, output_interval=1e-4, input=sig, output=["force.x"])
    assert len(r) > 10 and np.all(np.isfinite(r["force.x"]))
    r100 = fmpy.simulate_fmu(fmu, stop_time=2e-3, output_interval=1e-4, input=sig, output=["force.x"],
                             start_values={"materials.fluid.viscosity": 100.0})
    f50, f100 = r["force.x"][-1], r100["force.x"][-1]
    assert f50 < 0 and abs(f100 / f50 - 2) < 0.1, (f50, f100)

