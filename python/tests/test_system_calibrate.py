"""ris.System writes the TOML of `ris system`; ris.calibrate prints the fit of `ris calibrate`."""

import pytest
import ris
from conftest import cli_json, run_cli


def test_to_toml_is_what_ris_system_prints(tmp_path):
    sys = ris.System(cabinets=4, ey=0.24, slope=0.1, lip="hertz", damping_scale=2.0)
    cli = run_cli("system", "--cabinets", 4, "--ey", 0.24, "--slope", 0.1, "--lip", "hertz",
                  "--damping-scale", 2).stdout
    assert sys.to_toml() == cli
    path = tmp_path / "four.toml"
    path.write_text(sys.to_toml())
    assert ris.System.from_toml(str(path)) == sys
    assert (sys.cabinets, sys.ey, sys.to_dict()["bowl"]["lip"]) == (4, 0.24, "hertz")


def test_flat_keywords_reach_every_section():
    sys = ris.System(so=50.0, hertz_k=2000.0, damping_model="none", damping_law_slope=1.3,
                     ball_mass_kg=0.1, cabinet_mass_kg=600)
    d = sys.to_dict()
    assert d["bowl"]["lip_slope"] == 50.0 and d["bowl"]["hertz_k"] == 2000.0
    assert d["damping"]["model"] == "none" and d["damping"]["law"]["slope"] == 1.3
    assert d["balls"]["mass_kg"] == 0.1 and d["cabinet_mass_kg"] == 600.0
    assert ris.System() != sys


def test_calibrate_gives_the_cli_fit():
    rec = "data/free_response_N1.csv"
    fit = ris.calibrate([rec], fit=["slope", "damping_scale"], bounds={"slope": (0.05, 0.2)})
    cli = cli_json("calibrate", "--record", rec, "--fit", "slope,damping_scale",
                   "--bounds", "slope=0.05:0.2")
    fit.pop("wall_s"), cli.pop("wall_s")
    assert fit == cli
    assert fit["status"] and set(fit["fitted"]) == {"slope", "damping_scale"}
    assert abs(fit["fitted"]["slope"] - 0.097) < 5 * fit["stderr"]["slope"] + 1e-3


TWO = [{"mass_kg": 1100.0, "ex_m": 0.05, "ey_m": -0.2}, {"mass_kg": 400.0, "ex_m": -0.1, "ey_m": 0.15}]


def test_cabinets_listed_one_by_one_are_the_system_file():
    sys = ris.System(cabinet=TWO)
    assert sys.cabinets == 2 and sys.listed
    assert sys.cabinet_list == TWO
    assert abs(sys.ey - (1100.0 * -0.2 + 400.0 * 0.15) / 1500.0) < 1e-15
    from_file = ris.System.from_toml("data/systems/two_unequal.toml")
    assert from_file == sys
    assert sys.to_toml() == run_cli("system", "--system", "data/systems/two_unequal.toml").stdout
    # a uniform system lists its cabinets too, each the same
    assert ris.System(cabinets=3).cabinet_list == [{"mass_kg": 705.0, "ex_m": 0.0, "ey_m": 0.122}] * 3
    assert not ris.System().listed


def test_listed_cabinets_refuse_uniform_fields_and_lists():
    for bad in ({"ey": 0.1}, {"cabinet_mass_kg": 700.0}, {"cabinets": 3}):
        with pytest.raises(ValueError):
            ris.System(cabinet=TWO, **bad)
    with pytest.raises(ValueError, match="mass_kg"):
        ris.System(cabinet=[{"ex_m": 0.1}])
    with pytest.raises(ValueError, match="cabinets"):
        ris.ida(system=ris.System(cabinet=TWO), cabinets=[2], scales=[0.5], progress=False)


def test_listed_cabinets_simulate_and_study_as_the_cli():
    sys = ris.System(cabinet=TWO)
    run = ris.simulate(sys, ris.Record.free_response(), angle=90.0, duration=5.0)
    cli = cli_json("simulate", "--system", "data/systems/two_unequal.toml", "--free-response",
                   "--angle", 90, "--duration", 5)
    assert run.d_max_m == cli["d_max_m"] and run.theta_max_rad == cli["theta_max_rad"]
    study = ris.ida(system=sys, angles=[0.0], scales=[0.5, 1.0], progress=False)
    assert list(study.results["cabinets"]) == [2, 2]
