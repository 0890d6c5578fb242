from typer.testing import CliRunner

from vsrun import __version__
from vsrun.app.cli import app, covering_jobs

runner = CliRunner()


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert __version__ in result.output


def test_help_lists_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "vsrun" in result.output


def test_covering_jobs_compose_every_swept_value_once():
    grid = [[f"a={a}", f"b={b}", "c=0"] for a in range(4) for b in range(3)]
    kept = covering_jobs(grid)
    assert kept[0] == grid[0] and len(kept) == 1 + 3 + 2  # first job, then each new a, then each new b
    assert {o for job in kept for o in job} == {o for job in grid for o in job}
    assert covering_jobs([["a=1"], ["a=1"]]) == [["a=1"]]
