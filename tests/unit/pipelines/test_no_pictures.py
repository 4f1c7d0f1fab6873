"""``tsunami run --no-pictures`` draws nothing at the end; ``tsunami report DIR`` draws it later."""

from __future__ import annotations


def test_no_pictures_then_report_draws_the_run_plots(cli_here, tmp_path):
    """No plots/ or report.html after the run; the report command draws the run's plots and page."""
    out = tmp_path / "run"
    proc = cli_here("run", "hydrostatic-2d", "--out", str(out), "--t-end", "0.002", "--quiet",
                    "--threads", "1", "--no-pictures")
    assert proc.returncode == 0, proc.stderr
    assert not (out / "plots").exists() and not (out / "report.html").exists()
    assert "--no-pictures" in proc.stdout and "report" in proc.stdout
    assert (out / "particles.h5").is_file() and (out / "probes.csv").is_file()
    proc = cli_here("report", str(out))
    assert proc.returncode == 0, proc.stderr
    for name in ("height.png", "pressure.png", "particles_side.png"):
        assert (out / "plots" / name).stat().st_size > 0, name
    page = (out / "report.html").read_text()
    assert "data:image/png;base64" in page
