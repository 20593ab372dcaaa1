"""Ctrl-C stops a running study within a second and keeps its finished runs on disk."""

import os
import signal
import threading
import time

import pytest

import ris
from test_ida import rows


def test_sigint_stops_the_study_within_a_second_and_it_resumes(tmp_path):
    sent = []

    def interrupt():
        sent.append(time.monotonic())
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Timer(1.5, interrupt)
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        ris.ida(out=tmp_path, threads=2, progress=False, plots=False)
    stopped = time.monotonic()
    timer.join()
    assert sent and stopped - sent[0] < 1.0, f"stopped {stopped - sent[0]:.2f} s after SIGINT"
    kept = len(rows(tmp_path / "results.csv"))
    assert 0 < kept < 640
    again = ris.ida(out=tmp_path, threads=2, progress=False, plots=False)
    assert again.summary["points_resumed"] == kept
    assert again.summary["points_run"] == 640 - kept
