"""optiporous report: one self-contained report.html (tables, plots, provenance, the
optimization) that renders in a real headless browser with every image loaded and no console
error."""

from __future__ import annotations

import io
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from study_helpers import BASE, write_study

from optiporous.cli import main
from optiporous.study.report import write_report
from optiporous.study.runner import run_study

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture
def study_folder(tmp_path, fake) -> Path:
    run_study(write_study(tmp_path, BASE), stream=io.StringIO())
    return tmp_path / "out"


def test_the_report_is_self_contained(study_folder, capsys):
    assert main(["report", str(study_folder)]) == 0
    page = (study_folder / "report.html").read_text()
    assert capsys.readouterr().out.strip().endswith("report.html")
    assert "<h2>Results per design point</h2>" in page and "<h2>Provenance</h2>" in page
    assert re.search(r"<td>30\.\d ± 0\.\d</td>", page)  # k_eff of expansion 1.0, mW/m/K
    srcs = re.findall(r'src="([^"]+)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "http://" not in page and "https://" not in page  # nothing from outside


def test_a_folder_without_results_is_refused(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no summary.csv or best.json there" in capsys.readouterr().err


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (.ci/run installs it)")
def test_the_report_renders_in_a_real_browser(study_folder, tmp_path):
    page = write_report(study_folder).as_uri()
    profile = tmp_path / "profile"
    dom = subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            f"--user-data-dir={profile}",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=5000",
            "--dump-dom",
            page,
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert '<body data-images-ok="yes">' in dom.stdout, dom.stderr[-2000:]
    console = [line for line in dom.stderr.splitlines() if "CONSOLE" in line]
    assert not console, console
    shot = tmp_path / "report.png"
    subprocess.run(
        [
            CHROMIUM,
            *FLAGS,
            f"--user-data-dir={profile}",
            "--window-size=1200,1600",
            f"--screenshot={shot}",
            page,
        ],
        capture_output=True,
        timeout=120,
        check=True,
    )
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
