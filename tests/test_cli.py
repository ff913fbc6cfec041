"""The ``gyro-fmu`` command line as a user meets it: ``python -m system_examples.cli`` runs.

* bad inputs of every command exit with status 2 and exactly one stderr line
  ``gyro-fmu: error: ...``, never a traceback, and before any work (no output folder created);
* every ``--json`` output is strict JSON (no ``NaN``/``Infinity``);
* a closed stdout (``gyro-fmu modes | head -1``) ends quietly;
* Ctrl-C during ``gyro-fmu demo`` ends with status 130, one line, freed FMUs and consistent files.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from strict_json import loads as strict_json

CLI = [sys.executable, "-m", "system_examples.cli"]
ENV = {**os.environ, "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"}


def gyro_fmu(*argv: str, timeout: float = 120, cwd: Path | None = None
             ) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *argv], capture_output=True, text=True, timeout=timeout,
                          env=ENV, cwd=cwd)




@pytest.fixture(scope="module")
def a_file(tmp_path_factory) -> Path:
    """An existing regular file (for ``--out FILE`` and ``--out FILE/sub``)."""
    p = tmp_path_factory.mktemp("cli") / "FILE"
    p.write_text("not a folder\n")
    return p


# (argv, text the message must contain); FILE is replaced by an existing regular file
BAD_INPUTS = [
    # modes: --set out of range, malformed, unknown
    (["modes", "--set", "youngs_modulus=1e30"], "youngs_modulus"),
    (["modes", "--set", "tether_length=1e-12"], "tether_length"),
    (["modes", "--set", "thickness=1"], "thickness"),
    (["modes", "--set", "shear_factor=1e-20"], "shear_factor"),
    (["modes", "--set", "rotor_outer_radius=1"], "rotor_outer_radius"),
    (["modes", "--set", "tether_width=1e308"], "tether_width"),
    (["modes", "--set", "tether_width=1_000"], "not a decimal number"),
    (["modes", "--set", "tether_width=nan"], "not a decimal number"),
    (["modes", "--set", "tether_width=inf"], "not a decimal number"),
    (["modes", "--set", "tether_width=0x10"], "not a decimal number"),
    (["modes", "--set", "tether_width=1e400"], "floating-point range"),
    (["modes", "--set", "tether_width=-2e-6"], "tether_width"),
    (["modes", "--set", "tether_width"], "FIELD=VALUE"),
    (["modes", "--set", "colour=3"], "FIELD=VALUE"),
    (["modes", "--set", "x=nan"], "FIELD=VALUE"),
    (["modes", "--set", "rotor=1"], "FIELD=VALUE"),
    (["modes", "--set", "tether_length=3e-4"], "attach_radius"),
    (["modes", "--set", "tether_width=2e-6", "--set", "tether_width=3e-6"], "twice"),
    (["modes", "--preset", "nope"], "preset"),
    (["modes", "--set", "tether_width=1e-8"], "tilt mode"),  # in range: solver failure
    (["modes", "--plot", "FILE/sub"], "not a folder"),
    (["modes", "--plot", ""], "must name a folder"),
    (["modes", "--bogus"], "unrecognized"),
    # rom and bode
    (["rom", "--set", "Q_tilt=1e-30"], "Q_tilt"),
    (["rom", "--set", "Q_drive=-1"], "Q_drive"),
    (["rom", "--rate", "1,2"], "--rate must be three"),
    (["rom", "--rate", "a,b,c"], "--rate must be three"),
    (["rom", "--rate", "1,nan,0"], "--rate must be three"),
    (["rom", "--rate", "1,1e300,0"], "--rate must be three"),
    (["bode", "--rate", "1,,2"], "--rate must be three"),
    (["bode", "--out", "FILE/sub"], "not a folder"),
    (["bode", "--out", "/dev/null"], "not a folder"),
    # coupled
    (["coupled", "--modes", "0"], "--modes"),
    (["coupled", "--modes", "3"], "--modes"),
    (["coupled", "--modes", "1e3"], "--modes"),
    (["coupled", "--bias", "3", "--gap", "0"], "--gap"),
    (["coupled", "--gap", "-1e-6"], "--gap"),
    (["coupled", "--bias", "nan"], "--bias"),
    (["coupled", "--bias", "1000", "--gap", "1e-8"], "pull-in"),  # in range: unstable
    (["coupled", "--set", "thickness=1"], "thickness"),
    (["coupled", "--perturb", "tether5.width=1%"], "tether index"),
    (["coupled", "--perturb", "tether1.width=1"], "unit is required"),
    (["coupled", "--perturb", "tether1.width=-100%"], "positive"),
    (["coupled", "--perturb", "tether1.width=1%", "tether1.width=2nm"], "twice"),
    (["coupled", "--perturb", "width=1%"], "expected"),
    # montecarlo
    (["montecarlo", "--samples", "1000000000"], "--samples"),
    (["montecarlo", "--samples", "0"], "--samples"),
    (["montecarlo", "--samples", "1_000"], "--samples"),
    (["montecarlo", "--seed", "-1"], "--seed"),
    (["montecarlo", "--width-um", "-0.1"], "--width-um"),
    (["montecarlo", "--distribution", "cauchy"], "--distribution"),
    (["montecarlo", "--set", "youngs_modulus=1e30"], "youngs_modulus"),
    (["montecarlo", "--out", "FILE/sub"], "not a folder"),
    # build
    (["build", "--out", "/dev/null"], "not a folder"),
    (["build", "--out", ""], "must name a folder"),
    (["build", "--out", "FILE"], "not a folder"),
    (["build", "--out", "FILE/sub"], "not a folder"),
    # noise
    (["noise", "--seconds", "0"], "--seconds"),
    (["noise", "--seconds", "1e9"], "--seconds"),
    (["noise", "--seed", "-3"], "--seed"),
    (["noise", "--temperature", "-1"], "--temperature"),
    (["noise", "--sensor-seconds", "1"], "--sensor-seconds"),
    (["noise", "--set", "Q_tilt=-1"], "Q_tilt"),
    (["noise", "--out", "FILE/sub"], "not a folder"),
    (["noise", "--fmu-dir", "FILE"], "not a folder"),
    # demo
    (["demo", "--out", "FILE/sub"], "not a folder"),
    (["demo", "--fmu-dir", "FILE"], "not a folder"),
    (["demo", "--perturb", "tether1.width=-0.5"], "unit is required"),
    (["demo", "--perturb", "tether1.width=0%"], "all zero"),
    (["demo", "--no-imperfect", "--perturb", "tether1.width=1%"], "exclude"),
    (["demo", "--set", "tether_width=-1"], "tether_width"),
    (["demo", "--set", "tether_width=1e-8"], "too low for these electronics"),
    # the command itself
    ([], "required"),
    (["frobnicate"], "invalid choice"),
]


def _bad_argv(argv: list[str], a_file: Path, out: Path) -> list[str]:
    argv = [a.replace("FILE", str(a_file)) for a in argv]
    if argv[:1] in (["demo"], ["bode"], ["build"], ["noise"]) and "--out" not in argv:
        argv += ["--out", str(out)]  # nothing may be written before the error
    return argv


@pytest.fixture(scope="module")
def bad_runs(a_file, tmp_path_factory) -> dict:
    """Every :data:`BAD_INPUTS` run, four subprocesses at a time (each mostly imports)."""
    from concurrent.futures import ThreadPoolExecutor

    def run(i: int):
        cwd = tmp_path_factory.mktemp(f"bad{i}")
        out = gyro_fmu(*_bad_argv(BAD_INPUTS[i][0], a_file, cwd / "out"), cwd=cwd)
        return i, out, cwd

    with ThreadPoolExecutor(max_workers=4) as pool:
        return {i: (out, cwd) for i, out, cwd in pool.map(run, range(len(BAD_INPUTS)))}


@pytest.mark.parametrize("index", range(len(BAD_INPUTS)),
                         ids=[" ".join(a) or "(none)" for a, _ in BAD_INPUTS])
def test_bad_input_one_line_exit_2(index, bad_runs):
    needle = BAD_INPUTS[index][1]
    out, cwd = bad_runs[index]
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = out.stderr.splitlines()
    assert len(lines) == 1 and out.stderr.endswith("\n"), out.stderr
    assert lines[0].startswith("gyro-fmu: error: "), lines
    assert needle in lines[0], lines
    assert "Traceback" not in out.stderr and out.stdout == ""
    assert not (cwd / "out").exists() and not list(cwd.iterdir())  # no work was done


def test_bad_input_table_covers_every_command():
    assert len(BAD_INPUTS) >= 40
    commands = {a[0] for a, _ in BAD_INPUTS if a}
    assert commands >= {"modes", "rom", "bode", "coupled", "montecarlo", "build", "noise", "demo"}


@pytest.mark.parametrize("argv", [
    ["modes", "--json"],
    ["modes", "--json", "--set", "tether_width=2.0e-6"],
    ["rom", "--json", "--rate", "0,0,100"],
    ["rom", "--json", "--set", "Q_tilt=10"],
    ["rom", "--json", "--set", "thickness=1.5e-6"],
    ["coupled", "--json"],
    ["coupled", "--json", "--perturb", "tether1.width=-1%", "--set", "Q_tilt=2000"],
    ["montecarlo", "--json", "--samples", "8", "--seed", "1"],
], ids=" ".join)
def test_json_outputs_are_strict(argv):
    out = gyro_fmu(*argv)
    assert out.returncode == 0, out.stderr
    data = strict_json(out.stdout)
    assert isinstance(data, dict) and data
    for key, value in data.items():  # a null says why
        if value is None and not key.endswith("_note"):
            assert f"{key}_note" in data, key


def test_json_null_notes():
    data = strict_json(gyro_fmu("rom", "--json", "--set", "thickness=1.5e-6").stdout)
    assert data["minus_3db_hz"] is None and "not finite" in data["minus_3db_hz_note"]
    coupled = strict_json(gyro_fmu("coupled", "--json").stdout)
    assert coupled["tilt_axis_deg"] is None and coupled["tilt_axis_deg_note"]


def test_set_help_names_the_fields_command_which_lists_every_field_with_unit_and_range():
    out = gyro_fmu("coupled", "--help")
    assert out.returncode == 0
    text = " ".join(out.stdout.split())
    for needle in ("--set FIELD=VALUE", "'gyro-fmu fields'", "--modes", "--gap"):
        assert needle in text, needle
    assert "tether_width [m]" not in text  # the list lives in one place
    assert "1 to 1e+06" in " ".join(gyro_fmu("montecarlo", "--help").stdout.split())

    from reduced_order.physics.design import Design
    from reduced_order.physics.presets import preset

    listing = gyro_fmu("fields")
    assert listing.returncode == 0, listing.stderr
    rows = {line.split()[0]: line.split() for line in listing.stdout.splitlines()[1:]}
    data = strict_json(gyro_fmu("fields", "--json").stdout)["fields"]
    paper = preset("paper").parameter_values()
    assert [f["name"] for f in data] == [p.name for p in Design.parameters()] == list(rows)
    for field, p in zip(data, Design.parameters()):
        assert (field["unit"], field["minimum"], field["maximum"]) == (p.unit, p.minimum,
                                                                       p.maximum)
        assert rows[p.name][1] == p.unit
        assert field["presets"]["paper"] == paper.get(p.name)


def test_version_prints_the_package_version():
    from reduced_order.version import __version__

    out = gyro_fmu("--version")
    assert out.returncode == 0 and out.stdout == f"gyro-fmu {__version__}\n", out


def test_exit_statuses_are_listed_and_an_internal_error_is_3(monkeypatch, capsys):
    from system_examples import cli

    assert "exit status: 0 success; 1 a criterion failed; 2 a bad argument" in " ".join(
        gyro_fmu("--help").stdout.split())

    def bug(args):
        raise KeyError("a bug")

    parser = cli.build_parser

    def parser_with_bug():  # every command's function raises an unexpected exception
        p = parser()
        for action in p._subparsers._group_actions:
            for sub in action.choices.values():
                sub.set_defaults(func=bug)
        return p

    monkeypatch.setattr(cli, "build_parser", parser_with_bug)
    assert cli.main(["fields"]) == cli.INTERNAL_ERROR == 3
    err = capsys.readouterr().err
    assert err.startswith("gyro-fmu: error: internal error (KeyError: 'a bug')")
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize("command", ["modes", "backbone", "modematch"])
def test_plots_go_to_out_and_plot_is_the_same_option(command, tmp_path):
    for option in ("--out", "--plot"):
        out = tmp_path / option.strip("-")
        run = gyro_fmu(command, "--json", option, str(out), timeout=300)
        assert run.returncode == 0, run.stderr
        strict_json(run.stdout)
        assert [f for f in out.iterdir() if f.suffix == ".png"], (command, option)


def test_bode_and_build_take_json(tmp_path):
    bode = gyro_fmu("bode", "--json", "--out", str(tmp_path / "bode"))
    assert bode.returncode == 0, bode.stderr
    written = strict_json(bode.stdout)["written"]
    assert written and all(Path(p).is_file() for p in written)
    build = gyro_fmu("build", "--json", "--out", str(tmp_path / "fmus"), timeout=300)
    assert build.returncode == 0, build.stderr
    fmus = strict_json(build.stdout)["fmus"]
    assert set(fmus) == {"MemsGyro", "DriveElectronics", "SenseElectronics", "GyroSensor"}
    assert all(Path(p).is_file() for p in fmus.values())
    for name in ("MemsGyro", "GyroSensor"):  # a line before each step of seconds
        assert f"building {name}.fmu ..." in build.stderr, build.stderr


@pytest.mark.parametrize("lines_read", [1, 0])
def test_broken_pipe_is_quiet(lines_read):
    """``gyro-fmu modes | head -1``; with 0 lines the reader is gone before the first write, so
    the write surely fails with EPIPE."""
    proc = subprocess.Popen([*CLI, "modes"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=ENV)
    first = [proc.stdout.readline() for _ in range(lines_read)]
    proc.stdout.close()  # the reader goes away
    err = proc.stderr.read().decode()
    proc.stderr.close()
    rc = proc.wait(timeout=60)
    assert all(line.startswith(b"preset paper") for line in first)
    assert rc in (0, 141) and "Traceback" not in err and "BrokenPipe" not in err, (rc, err)
    assert err == "", err


def test_python_m_montecarlo_entry_point_is_gone():
    out = subprocess.run([sys.executable, "-m", "reduced_order.studies.montecarlo", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert "usage" not in out.stdout


# --------------------------------------------------------------------------- Ctrl-C in the demo
@pytest.mark.slow
# while the demo runs (about 11 s with built FMUs since the FMI runtime of issue 10; a Ctrl-C
# after the process has finished its work lands in Python's own shutdown)
@pytest.mark.parametrize("delay_s", [1.0, 3.0, 4.5, 6.0])
def test_demo_sigint(delay_s, fmu_dir, tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.Popen([*CLI, "demo", "--out", str(out), "--fmu-dir", str(fmu_dir)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    time.sleep(delay_s)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, stderr[-2000:])
    assert "Traceback" not in stderr and "Segmentation fault" not in stderr, stderr[-2000:]
    assert stderr.rstrip("\n").splitlines()[-1] == "gyro-fmu: interrupted", stderr[-2000:]
    assert stderr.count("gyro-fmu:") == 1
    if (out / "results.json").exists():
        strict_json((out / "results.json").read_text())
    assert not list(out.glob(".*.tmp")) if out.exists() else True


def test_ctrl_c_swallowed_inside_an_fmu_is_still_an_interruption(monkeypatch, capsys):
    """Ctrl-C that arrives while an FMU runs its own Python code (instantiation) comes back as the
    FMU's failure, not as KeyboardInterrupt: the CLI reports the interruption (130), not an
    internal error (the CI failure of test_demo_sigint[3.0])."""
    from system_examples import cli

    def instantiate_interrupted(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler runs here
        except KeyboardInterrupt:
            raise RuntimeError("Failed to instantiate model") from None  # as fmpy reports it

    monkeypatch.setattr(cli, "cmd_modes", instantiate_interrupted)
    assert cli.main(["modes"]) == 130
    assert capsys.readouterr().err == "gyro-fmu: interrupted\n"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_c_inside_exec_string_code_still_exits_130(tmp_path):
    """Ctrl-C handled while code that exec() ran from a string executes (how dataclass, namedtuple
    and scipy.stats methods are made at import) still ends ``python -m`` with 130: CPython would
    end such a process by SIGINT (-2) whatever its status (the CI failure of
    test_demo_sigint[4.5])."""
    (tmp_path / "sitecustomize.py").write_text(
        "import argparse\n"
        "parse = argparse.ArgumentParser.parse_args\n"
        "def interrupted_parse(self, *args, **kwargs):\n"
        "    exec('import os, signal\\nos.kill(os.getpid(), signal.SIGINT)\\n"
        "for _ in range(1000): pass')\n"
        "    return parse(self, *args, **kwargs)\n"
        "argparse.ArgumentParser.parse_args = interrupted_parse\n")
    env = {**ENV, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    out = subprocess.run([*CLI, "modes"], capture_output=True, text=True, timeout=60, env=env)
    assert (out.returncode, out.stderr) == (130, "gyro-fmu: interrupted\n")


def test_noise_json_and_allan_plot(fmu_dir, tmp_path):
    out = gyro_fmu("noise", "--json", "--seconds", "0.32", "--sensor-seconds", "20", "--fmu-dir",
                   str(fmu_dir), "--out", str(tmp_path), timeout=300)
    assert out.returncode == 0, out.stderr
    data = strict_json(out.stdout)
    for key in ("drive_amplitude_rad", "temperature_K", "Q_tilt", "arw_deg_rt_h",
                "bias_instability_deg_h", "budget", "allan"):
        assert key in data, key
    budget = {b["source"]: b["arw_deg_rt_h"] for b in data["budget"]}
    assert list(budget) == ["thermomechanical", "pickoff", "flicker", "quantisation"]
    # 0.583 deg/sqrt(h) at a drive amplitude of 0.01 rad, as 1 / a (the JSON's amplitude)
    assert budget["thermomechanical"] == pytest.approx(0.583 * 0.01 / data["drive_amplitude_rad"],
                                                       rel=1e-3)
    assert data["arw_deg_rt_h"]["predicted"] == pytest.approx(
        np.sqrt(np.sum(np.square(list(budget.values())))))  # independent sources add in power
    # the bias instability: the minimum of the predicted Allan deviation / 0.664 is the flicker
    # floor (10.8 deg/h) within 30 %; a 20 s record is far short of 10 tau of that minimum
    flicker = data["budget"][2]["bias_instability_deg_h"]
    bias = data["bias_instability_deg_h"]
    assert flicker == pytest.approx(10.8 * 0.002 / data["drive_amplitude_rad"], rel=0.01)
    assert bias["predicted"] == pytest.approx(flicker, rel=0.3)
    assert data["bias_instability_tau_s"] > 0.1 * data["sensor_s"]
    assert bias["simulated"] is None and "shorter than 10 tau_min" in bias["simulated_note"]
    predicted = data["predicted_allan"]["adev_rad_s"]
    assert data["predicted_allan"]["tau_s"][-1] >= data["bias_instability_tau_s"]
    assert min(predicted) / 0.664 == pytest.approx(np.radians(bias["predicted"]) / 3600)
    assert len(data["allan"]["tau_s"]) == len(data["allan"]["adev_rad_s"]) > 5
    assert len(data["sensor_allan"]["tau_s"]) == len(data["sensor_allan"]["predicted_rad_s"])
    assert (tmp_path / "allan.png").stat().st_size > 10_000


def test_progress_on_a_pipe_is_whole_lines():
    """A log file or pipe gets lines, not the ``\\r`` redraws of a terminal."""
    out = gyro_fmu("montecarlo", "--samples", "40", "--batch-size", "4", "--scheduler", "none")
    assert out.returncode == 0, out.stderr
    assert "\r" not in out.stderr
    lines = [line for line in out.stderr.splitlines() if line.startswith("Monte Carlo [")]
    assert lines[0].startswith("Monte Carlo [....") and " 40/40 " in lines[-1]
    assert 2 <= len(lines) <= 11  # the start and at most every tenth
