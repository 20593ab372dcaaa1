"""Bad input raises ValueError, OSError or ris.SolverError with the CLI's message."""

import numpy as np
import pytest

import ris
from conftest import run_cli


def cli_error(*args):
    p = run_cli(*args, check=False)
    assert p.returncode != 0
    return p.stderr


def test_a_missing_file_is_an_oserror_naming_it(tmp_path):
    path = tmp_path / "nope.csv"
    with pytest.raises(OSError, match="nope.csv") as e:
        ris.Record.read(str(path))
    assert str(e.value) in cli_error("simulate", "--record", path)
    with pytest.raises(OSError, match="nope.toml"):
        ris.System.from_toml(str(tmp_path / "nope.toml"))
    with pytest.raises(OSError, match="nope.csv"):
        ris.calibrate([str(path)])


def test_a_bad_record_is_a_valueerror_with_file_line_and_field(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("t,ag\n0,0\n0.01,zero\n0.02,0\n")
    with pytest.raises(ValueError, match=r"bad.csv:3: ag") as e:
        ris.Record.read(str(path))
    assert str(e.value) in cli_error("simulate", "--record", path)


def test_a_bad_system_is_a_valueerror_with_the_cli_message(tmp_path):
    with pytest.raises(ValueError, match="invalid system") as e:
        ris.System(cabinets=2, ey=0.9)
    inner = str(e.value).removeprefix("invalid system: ")
    assert inner in cli_error("system", "--cabinets", 2, "--ey", 0.9)
    with pytest.raises(ValueError, match="unknown field 'colour'"):
        ris.System(colour=3)
    with pytest.raises(ValueError, match="lip"):
        ris.System(lip="rubber")
    bad = tmp_path / "bad.toml"
    bad.write_text("cabinets = 'two'\n")
    with pytest.raises(ValueError, match="bad.toml"):
        ris.System.from_toml(str(bad))


def test_bad_arguments_are_valueerrors():
    rec, sys = ris.Record.builtin(), ris.System()
    with pytest.raises(ValueError, match="method: unknown method"):
        ris.simulate(sys, rec, method="rk4")
    with pytest.raises(ValueError, match="model"):
        ris.simulate(sys, rec, model="fast")
    with pytest.raises(ValueError, match="scale NaN: expected a finite number"):
        ris.simulate(sys, rec, scale=float("nan"))
    with pytest.raises(ValueError, match="atol 0: expected a positive number"):
        ris.simulate(sys, rec, atol=0.0)
    with pytest.raises(ValueError, match="history_dt"):
        ris.simulate(sys, rec, history_dt=0.0)
    with pytest.raises(ValueError, match="damping must be in"):
        ris.spectrum(rec, damping=1.5)
    with pytest.raises(ValueError, match="free-response pulse"):
        ris.ida(records=[ris.Record.free_response()], progress=False)
    with pytest.raises(ValueError, match="threads 0"):
        ris.ida(threads=0, progress=False)
    with pytest.raises(ValueError, match="unknown parameter|fit"):
        ris.calibrate(["data/free_response_N1.csv"], fit=["colour"])


def test_bad_arrays_are_valueerrors():
    t = np.arange(0, 1, 0.1)
    with pytest.raises(ValueError, match="ag has 3 samples and t has 10"):
        ris.Record(t, ag=[1, 2, 3])
    with pytest.raises(ValueError, match="time must increase strictly"):
        ris.Record(t[::-1], ag=t)
    with pytest.raises(ValueError, match="not finite"):
        ris.Record(t, ag=np.full(10, np.nan))
    with pytest.raises(ValueError, match="give ag="):
        ris.Record(t, agx=t)


def test_a_run_that_fails_to_integrate_is_a_solver_error():
    with pytest.raises(ris.SolverError, match="more than 50 steps") as e:
        ris.simulate(ris.System(), ris.Record.builtin(), max_steps=50)
    assert isinstance(e.value, RuntimeError)
    assert str(e.value) in cli_error("simulate", "--record", "data/surrogate_floor.csv", "--max-steps", 50)


def test_a_different_study_in_the_directory_is_refused(tmp_path):
    ris.ida(cabinets=[1], ey=[0.0], angles=[0.0], scales=[0.3], out=tmp_path, progress=False)
    with pytest.raises(ValueError, match="holds a different study"):
        ris.ida(cabinets=[2], ey=[0.0], angles=[0.0], scales=[0.3], out=tmp_path, progress=False)
