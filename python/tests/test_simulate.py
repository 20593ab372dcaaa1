"""ris.simulate gives the numbers of `ris simulate`, field by field."""

import csv

import numpy as np
import pytest

import ris
from conftest import DATA, cli_json, northridge, run_cli

FLOOR = "data/surrogate_floor.csv"


def same_as_cli(py: dict, cli: dict):
    """Every field equal, the wall time aside."""
    py, cli = dict(py), dict(cli)
    py.pop("wall_s"), cli.pop("wall_s")
    assert py == cli


def cli_case(system_args, source_args, scale, method, extra=()):
    return cli_json("simulate", *system_args, *source_args, "--scale", scale, "--method", method, *extra)


CASES = [(n, m) for n in (1, 2, 4, 8) for m in ("dopri5", "auto")] + [
    (1, "radau5"), (2, "radau5"), (2, "rodas"), (4, "rodas"),
]


@pytest.mark.parametrize("n,method", CASES)
def test_the_floor_record_gives_the_cli_numbers(n, method):
    rec = ris.Record.read(FLOOR)
    run = ris.simulate(ris.System(cabinets=n, ey=0.24), rec, scale=0.8, method=method, history_dt=None)
    cli = cli_case(["--cabinets", n, "--ey", 0.24], ["--record", FLOOR], 0.8, method)
    same_as_cli(run.to_dict(), cli)
    assert run.a_max_g == cli["a_max_g"] and run.history is None


@pytest.mark.parametrize("n", [1, 2, 4, 8])
def test_the_free_response_gives_the_cli_numbers(n):
    run = ris.simulate(ris.System(cabinets=n), ris.Record.free_response(), history_dt=None)
    same_as_cli(run.to_dict(), cli_case(["--cabinets", n], ["--free-response"], 1.0, "dopri5"))


@pytest.mark.parametrize("n,method", [(2, "dopri5"), (4, "auto"), (8, "dopri5")])
def test_northridge_gives_the_cli_numbers(n, method):
    path = northridge()
    run = ris.simulate(ris.System(cabinets=n), ris.Record.read(str(path)), scale=2.0,
                       angle=30.0, method=method, history_dt=None)
    cli = cli_case(["--cabinets", n], ["--record", path, "--angle", 30], 2.0, method)
    same_as_cli(run.to_dict(), cli)


def test_options_reach_the_run_as_on_the_command_line():
    sys = ris.System(cabinets=2, slope=0.1, lip="hertz", damping_scale=0.5)
    run = ris.simulate(sys, ris.Record.read(FLOOR), scale=0.9, angle=90, rtol=1e-7, atol=1e-10,
                       duration=12.0, kinks=False, model="generic", history_dt=None,
                       peak_dt=2e-3, peaks="model")
    cli = cli_json("simulate", "--cabinets", 2, "--slope", 0.1, "--lip", "hertz",
                   "--damping-scale", 0.5, "--record", FLOOR, "--scale", 0.9, "--angle", 90,
                   "--rtol", 1e-7, "--atol", 1e-10, "--duration", 12, "--kinks", "off",
                   "--model", "generic", "--peak-dt", 2e-3, "--peaks", "model")
    same_as_cli(run.to_dict(), cli)
    assert run.model == "generic" and run.duration_s == 12.0


def test_kept_kink_steps_are_the_cli_ones():
    run = ris.simulate(ris.System(cabinets=8), ris.Record.read(FLOOR), scale=0.9, rtol=1e-4,
                       duration=12.0, kink_redo_error=0.01, kink_error=0.0, history_dt=None)
    cli = cli_json("simulate", "--cabinets", 8, "--record", FLOOR, "--scale", 0.9,
                   "--rtol", 1e-4, "--duration", 12, "--kink-redo-error", 0.01,
                   "--kink-error", 0)
    same_as_cli(run.to_dict(), cli)
    exact = ris.simulate(ris.System(cabinets=8), ris.Record.read(FLOOR), scale=0.9, rtol=1e-4,
                         duration=12.0, kink_error=0.0, history_dt=None)
    assert run.kink_redo_error == 0.01 and exact.kink_redo_error == 0.0
    assert run.rhs_evals < exact.rhs_evals


def test_bounded_kink_steps_are_the_cli_ones_and_the_default():
    record = ris.Record.read(FLOOR)
    run = ris.simulate(ris.System(cabinets=8), record, scale=0.9, rtol=1e-6,
                       duration=12.0, history_dt=None)
    cli = cli_json("simulate", "--cabinets", 8, "--record", FLOOR, "--scale", 0.9,
                   "--rtol", 1e-6, "--duration", 12)
    same_as_cli(run.to_dict(), cli)
    assert run.kink_error == 0.1 and cli["kink_error"] == 0.1
    exact = ris.simulate(ris.System(cabinets=8), record, scale=0.9, rtol=1e-6,
                         duration=12.0, kink_error=0.0, history_dt=None)
    assert exact.kink_error == 0.0
    assert run.rhs_evals < exact.rhs_evals and run.rejected < exact.rejected
    assert abs(run.d_max_m - exact.d_max_m) < 1e-4 * exact.d_max_m
    with pytest.raises(ValueError, match="kink_error"):
        ris.simulate(ris.System(cabinets=1), record, kink_error=-1.0, history_dt=None)


def test_the_history_is_the_cli_history(tmp_path):
    out = tmp_path / "h.csv"
    run = ris.simulate(ris.System(cabinets=2), ris.Record.read(FLOOR), scale=0.5, history_dt=0.01)
    run_cli("simulate", "--cabinets", 2, "--record", FLOOR, "--scale", 0.5,
            "--history", out, "--history-dt", 0.01)
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    assert list(run.history) == rows[0]
    for i, name in enumerate(rows[0]):
        np.testing.assert_array_equal(run.history[name], [float(r[i]) for r in rows[1:]])
    assert run.history["t_s"][-1] == pytest.approx(run.duration_s, abs=0.01)
    assert "a2y_g" in run.history and "a3x_g" not in run.history


def test_the_builtin_record_is_the_committed_floor_csv():
    built, read = ris.Record.builtin(), ris.Record.read(str(DATA / "surrogate_floor.csv"))
    assert built == read
    a = ris.simulate(ris.System(), built, scale=0.6, history_dt=None)
    b = ris.simulate(ris.System(), read, scale=0.6, history_dt=None)
    assert (a.a_max_g, a.d_max_m, a.steps) == (b.a_max_g, b.d_max_m, b.steps)
