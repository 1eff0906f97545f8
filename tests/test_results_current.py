"""The committed results are this code's: every stored job under results/ carries the code
fingerprint of the stages as they are now. A change of the packing, geometry, solver, job or
fixedmath code fails here until the results are recomputed (README: "Studies"), so a fresh
clone never serves numbers of other code as current."""

from __future__ import annotations

import json
from pathlib import Path

from optiporous.study.fingerprint import code_fingerprint, is_current

RESULTS = Path(__file__).parents[1] / "results"


def test_every_committed_job_is_current():
    records = sorted(RESULTS.glob("*/jobs/*/result.json"))
    assert len(records) >= 100  # the paper studies, the quickstart and the optimization
    stale = [
        str(p.relative_to(RESULTS)) for p in records if not is_current(json.loads(p.read_text()))
    ]
    assert not stale, (
        f"{len(stale)} committed jobs were made by other code (fingerprint now "
        f"{code_fingerprint()}), e.g. {stale[:3]}: recompute them with `optiporous run` / "
        "`optiporous optimize` on the committed studies"
    )
