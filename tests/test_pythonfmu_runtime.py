"""The slaves are pythonfmu slaves: importable in the source tree, and packed by pythonfmu's
builder with its binary they give the project runtime's results."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from pythonfmu import Fmi2Slave

from fmu_src.build import FMU_NAMES, build_all
from fmu_src.checks import fmpy_validate

SLAVE_MODULES = {"MemsGyro": "mems_gyro_slave", "DriveElectronics": "drive_electronics_slave",
                 "SenseElectronics": "sense_electronics_slave", "GyroSensor": "gyro_sensor_slave"}

# pythonfmu 0.7.0's binary reads freed memory in its finalizer at process exit (valgrind:
# finalizePythonInterpreter, in _dl_fini after the exit handlers), which now and then aborts
# the process ("corrupted double-linked list") after every result is written. The child
# processes below leave with os._exit once their results are out, so that the tests compare
# results (the project runtime's exit is checked by the C-host tests).
#: a default-experiment run of MemsGyro.fmu with its noise on, changing rates and a torque;
#: saved as one array (time and every output)
SIMULATE = textwrap.dedent("""
    import os
    import sys
    import numpy as np
    from fmpy import simulate_fmu
    t = np.linspace(0.0, 1e-3, 101)
    signals = np.zeros(t.size, dtype=[("time", float), ("rate_2", float), ("rate_3", float),
                                      ("torque_1", float)])
    signals["time"] = t
    signals["rate_2"] = 0.5 * np.sin(2e3 * t)
    signals["rate_3"] = np.where(t > 4e-4, 0.2, 0.0)
    signals["torque_1"] = 1e-9 * np.cos(9e4 * t)
    r = simulate_fmu(sys.argv[1], input=signals, start_values={
        "initial_theta_1": 1e-3, "noise_enabled": True, "noise_seed": 5, "temperature": 320.0})
    np.save(sys.argv[2], np.column_stack([r[n] for n in r.dtype.names]))
    os._exit(0)  # no exit handlers (see above)
""")


@pytest.fixture(scope="module")
def pythonfmu_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("pythonfmu_fmus")
    build_all(d, runtime="pythonfmu")
    return d


@pytest.mark.parametrize("name", FMU_NAMES)
def test_every_slave_is_a_pythonfmu_slave_in_the_source_tree(name):
    module = __import__(f"fmu_src.{SLAVE_MODULES[name]}", fromlist=[name])
    cls = getattr(module, name)
    assert issubclass(cls, Fmi2Slave)
    slave = cls(instance_name="tree")  # pythonfmu's constructor keywords
    assert slave.instance_name == "tree" and slave.description == cls.description


@pytest.mark.parametrize("name", FMU_NAMES)
def test_pythonfmu_packs_each_fmu_with_its_binaries(pythonfmu_dir, name):
    path = pythonfmu_dir / f"{name}.fmu"
    with zipfile.ZipFile(path) as z:
        files = set(z.namelist())
    assert {f"binaries/linux64/{name}.so", f"binaries/win64/{name}.dll",
            "resources/slavemodule.txt", "resources/pythonfmu/fmi2slave.py"} <= files
    assert not any("gyrofmu" in f for f in files)  # none of the project runtime's files
    assert fmpy_validate(path) == []


REPEAT = textwrap.dedent("""
    import os
    import sys
    from fmpy import simulate_fmu
    for path in sys.argv[1:]:
        for _ in range(3):
            simulate_fmu(path, stop_time=1e-5)
    print("survived", flush=True)
    os._exit(0)  # no exit handlers (see above)
""")


def test_each_fmu_instantiates_again_and_again_in_one_process(pythonfmu_dir):
    """pythonfmu 0.7.0's binary releases a reference to the slave module's namespace at each
    instantiation; the build holds one more per run, so three runs of each FMU in one process
    do not free it (the electronics FMUs crashed at the second)."""
    out = subprocess.run([sys.executable, "-c", REPEAT,
                          *(str(pythonfmu_dir / f"{n}.fmu") for n in FMU_NAMES)],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "survived" in out.stdout, (out.returncode, out.stderr[-2000:])


def _simulate(path, out):
    run = subprocess.run([sys.executable, "-c", SIMULATE, str(path), str(out)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, (str(path), run.returncode, run.stderr[-2000:])
    return np.load(out)


def test_pythonfmu_memsgyro_equals_the_project_runtime(pythonfmu_dir, fmu_dir, tmp_path):
    """simulate_fmu, each in a fresh interpreter, noise on: equal to 1e-12 of full scale."""
    theirs = _simulate(pythonfmu_dir / "MemsGyro.fmu", tmp_path / "pythonfmu.npy")
    ours = _simulate(fmu_dir / "MemsGyro.fmu", tmp_path / "project.npy")
    assert theirs.shape == ours.shape and ours.shape[0] > 100
    scale = np.max(np.abs(ours), axis=0)
    assert np.all(scale > 0.0)
    assert np.all(np.max(np.abs(theirs - ours), axis=0) <= 1e-12 * scale)


def test_pythonfmu_binary_discards_a_step_outside_the_ranges(pythonfmu_dir):
    """A rate beyond its range is fmi2Discard with the state unchanged; a restored state
    repeats the trajectory."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    path = pythonfmu_dir / "MemsGyro.fmu"
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="discard")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.setReal([vr["initial_theta_1"]], [1e-3])
        fmu.exitInitializationMode()
        h = 1e-6
        fmu.doStep(0.0, h)
        state = fmu.getFMUstate()
        before = fmu.getReal([vr["theta_1"]])
        fmu.setReal([vr["rate_2"]], [1e308])
        with pytest.raises(FMICallException) as err:
            fmu.doStep(h, h)
        assert err.value.status == 2  # fmi2Discard
        assert fmu.getReal([vr["theta_1"]]) == before
        fmu.setReal([vr["rate_2"]], [1.0])
        fmu.doStep(h, h)
        after = fmu.getReal([vr["theta_1"], vr["theta_2"]])
        fmu.setFMUstate(state)  # the held inputs too
        fmu.setReal([vr["rate_2"]], [1.0])
        fmu.doStep(h, h)
        assert fmu.getReal([vr["theta_1"], vr["theta_2"]]) == after
        fmu.freeFMUstate(state)
    finally:
        fmu.terminate()
        fmu.freeInstance()
