"""ris.System writes the TOML of `ris system`; ris.calibrate prints the fit of `ris calibrate`."""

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
