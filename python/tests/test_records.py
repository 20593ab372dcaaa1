"""Records in and out of numpy: arrays equal the same record read from a CSV."""

import numpy as np
import pytest

import ris


def write_csv(path, header, cols):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for row in zip(*cols):
            f.write(",".join(repr(float(v)) for v in row) + "\n")


def test_a_one_component_record_from_arrays_equals_its_csv(tmp_path):
    t = np.arange(0, 8, 0.01)
    ag = 2.5 * np.sin(2 * np.pi * 1.3 * t) * np.exp(-0.2 * t)
    write_csv(tmp_path / "r.csv", ["t", "ag"], [t, ag])
    read = ris.Record.read(str(tmp_path / "r.csv"))
    made = ris.Record(t, ag=ag)
    assert made == read and not made.biaxial
    np.testing.assert_array_equal(made.t, read.t)
    np.testing.assert_array_equal(made.agx, ag)
    np.testing.assert_array_equal(made.agy, np.zeros_like(t))
    sys = ris.System(cabinets=2)
    a = ris.simulate(sys, made, history_dt=None).to_dict()
    b = ris.simulate(sys, read, history_dt=None).to_dict()
    for k in ("a_max_g", "d_max_m", "theta_max_rad", "steps", "rhs_evals"):
        assert a[k] == b[k]


def test_a_two_component_record_from_arrays_equals_its_csv(tmp_path):
    t = np.linspace(0, 5, 501)
    agx, agy = np.sin(3 * t), 0.5 * np.cos(2 * t) - 0.5
    write_csv(tmp_path / "b.csv", ["t", "agx", "agy"], [t, agx, agy])
    made = ris.Record(t, agx=agx, agy=agy)
    assert made == ris.Record.read(str(tmp_path / "b.csv")) and made.biaxial
    np.testing.assert_array_equal(made.agy, agy)
    assert len(made) == 501 and made.duration == 5.0


def test_lists_and_integers_are_accepted():
    rec = ris.Record([0, 1, 2], ag=[0, 1, 0])
    assert rec.t.dtype == np.float64 and list(rec.agx) == [0.0, 1.0, 0.0]


def test_records_differ_when_their_samples_do():
    t = np.arange(0, 1, 0.1)
    assert ris.Record(t, ag=np.ones_like(t)) != ris.Record(t, ag=2 * np.ones_like(t))


def test_the_free_response_pulse_is_sampled_for_inspection():
    p = ris.Record.free_response()
    assert p.name and p.t[0] == 0.0 and np.max(np.abs(p.agx)) > 1.0
    assert np.all(np.diff(p.t) > 0)


def test_spectrum_matches_the_cli(cli, tmp_path):
    out = tmp_path / "s.csv"
    cli("spectrum", "builtin", "--damping", 0.05, "--periods", "0.1,2", "--count", 12, "--out", out)
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    periods, psa = ris.spectrum(ris.Record.builtin(), damping=0.05, periods=rows[:, 0])
    np.testing.assert_array_equal(periods, rows[:, 0])
    np.testing.assert_allclose(psa, rows[:, 1], rtol=1e-5)
    p, a = ris.spectrum(ris.Record.builtin())
    assert p.shape == a.shape == (200,) and np.all(a > 0)
