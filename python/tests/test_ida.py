"""ris.ida runs the study `ris ida` runs: the same files, the same values."""

import csv

import numpy as np
import pytest

import ris

GRID = dict(cabinets=[1, 2], ey=[0.0, 0.24], angles=[0.0], scales=[0.55, 0.65, 0.75])
CLI_GRID = ["--cabinets", "1,2", "--ey", "0,0.24", "--angles", "0", "--scales", "0.55,0.65,0.75"]


def rows(path, drop=("wall_s",)):
    """A CSV's rows as dicts, without the columns that may differ between runs."""
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in drop} for r in csv.DictReader(f)]


def by_key(rs):
    return {tuple(r[k] for k in ("record", "cabinets", "ex_m", "ey_m", "angle_deg", "scale")): r for r in rs}


@pytest.fixture(scope="module")
def cli_study(tmp_path_factory):
    from conftest import run_cli

    d = tmp_path_factory.mktemp("cli") / "study"
    run_cli("ida", *CLI_GRID, "--no-plots", "--threads", 2, "--out", d)
    return d


def test_the_study_files_equal_the_cli_files(tmp_path, cli_study):
    study = ris.ida(**GRID, threads=2, out=tmp_path / "py", progress=False, plots=False)
    assert by_key(rows(tmp_path / "py" / "results.csv")) == by_key(rows(cli_study / "results.csv"))
    assert rows(tmp_path / "py" / "performance.csv") == rows(cli_study / "performance.csv")
    assert (tmp_path / "py" / "study.json").read_text() == (cli_study / "study.json").read_text()
    assert study.summary["points_run"] == 12 and study.summary["failed"] == 0
    assert study.out == str(tmp_path / "py")


def test_the_arrays_hold_the_csv_columns(cli_study):
    study = ris.ida(**GRID, progress=False)
    assert study.out is None
    cli = by_key(rows(cli_study / "results.csv", drop=()))
    header = list(next(iter(cli.values())))
    assert list(study.results) == header
    assert set(study.performance) == set(rows(cli_study / "performance.csv", drop=())[0])
    for i in range(12):
        r = {k: study.results[k][i] for k in header}
        match = [c for c in cli.values()
                 if c["record"] == r["record"] and int(c["cabinets"]) == r["cabinets"]
                 and float(c["ey_m"]) == r["ey_m"] and float(c["scale"]) == r["scale"]]
        assert len(match) == 1, r
        c = match[0]
        for k in ("a_max_g", "d_max_m", "theta_max_rad", "steps", "rhs_evals"):
            assert r[k] == float(c[k]), k
        assert r["impact"] == (c["impact"] == "true")
        assert r["response_type"] == c["response_type"] and r["status"] == c["status"]
    assert study.results["a_max_g"].dtype == np.float64
    assert study.results["status"].dtype == object


def test_a_rerun_resumes_from_the_directory(tmp_path):
    first = ris.ida(**GRID, out=tmp_path, progress=False, plots=False)
    again = ris.ida(**GRID, out=tmp_path, progress=False, plots=False)
    assert (again.summary["points_resumed"], again.summary["points_run"]) == (12, 0)
    np.testing.assert_array_equal(first.results["a_max_g"], again.results["a_max_g"])


def test_a_failed_run_is_a_row_with_its_status():
    study = ris.ida(cabinets=[2], ey=[0.0], angles=[0.0], scales=[0.5], max_steps=20, progress=False)
    assert study.summary["failed"] == 1
    assert study.results["status"][0].startswith("failed")
    assert "20 steps" in study.results["status"][0]


def test_pandas_tables_when_pandas_is_installed():
    pd = pytest.importorskip("pandas")
    res, perf = ris.ida(cabinets=[1], ey=[0.0], angles=[0.0], scales=[0.3, 0.6], progress=False).to_pandas()
    assert isinstance(res, pd.DataFrame) and len(res) == 2 and "a_max_g" in res
    assert isinstance(perf, pd.DataFrame)


def test_progress_is_reported_in_plain_text_without_tqdm(monkeypatch, capsys):
    import builtins

    real = builtins.__import__

    def no_tqdm(name, *a, **k):
        if name.startswith("tqdm"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_tqdm)
    ris.ida(cabinets=[1, 2, 4], ey=[0.0, 0.24], angles=[0.0, 90.0], threads=1)
    err = capsys.readouterr().err
    assert "ris.ida:" in err and "/240 runs" in err
