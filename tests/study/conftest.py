"""Fixtures of the study tests."""

from __future__ import annotations

import pytest
from study_helpers import FakeJob


@pytest.fixture
def fake(monkeypatch):
    """Replace the job by :class:`FakeJob` (serial executor only: same process)."""
    from optiporous.study import worker

    job = FakeJob()
    monkeypatch.setattr(worker, "evaluate", job)
    return job
