"""Shared fixtures: the repository's data, and the `ris` command-line binary to compare with."""

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
DATA = REPO / "data"
#: real records, when the machine has them (the repository ships only data it makes itself)
SHARED_RECORDS = pathlib.Path(os.environ.get("RIS_RECORDS", "/work/shared/records"))


def cli_path() -> pathlib.Path:
    """The `ris` binary: $RIS_BIN, else the workspace's release build."""
    env = os.environ.get("RIS_BIN")
    path = pathlib.Path(env) if env else REPO / "target" / "release" / "ris"
    if not path.exists():
        raise RuntimeError(
            f"the ris binary is not at {path}: run `cargo build --release` or set RIS_BIN"
        )
    return path


def run_cli(*args, check=True):
    """Runs `ris ARGS` in the repository; returns the completed process."""
    p = subprocess.run([str(cli_path()), *map(str, args)], cwd=REPO, capture_output=True, text=True)
    if check and p.returncode != 0:
        raise AssertionError(f"ris {args} failed: {p.stderr}")
    return p


def cli_json(*args):
    """The JSON line `ris ARGS` prints."""
    return json.loads(run_cli(*args).stdout)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(autouse=True)
def in_repo(monkeypatch):
    """Tests run in the repository, so relative record paths are the CLI's."""
    monkeypatch.chdir(REPO)


def northridge():
    """The Northridge AT2, or a skip saying why not."""
    path = SHARED_RECORDS / "RSN960_NORTHR_LOS270.AT2"
    if not path.exists():
        pytest.skip(f"no PEER record at {path} (set RIS_RECORDS to a folder holding RSN960_NORTHR_LOS270.AT2)")
    return path
