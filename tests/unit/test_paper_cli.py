"""Bad input to `sonine paper`: one line on stderr, exit 2, nothing written."""

import pytest

from sonine.cli import main

BAD_PAPER = [
    (["--scale", "huge"], "--scale"),
    (["--workers", "0"], "--workers"),
    (["--scheduler", "localhost"], "scheduler"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--workers", "2"], "--workers and --scheduler"),
]


@pytest.mark.parametrize("args, word", BAD_PAPER)
def test_bad_paper_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, args, word):
    out_dir = tmp_path / "out"
    assert main(["paper", "--out", str(out_dir), *args]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and err.startswith("sonine: error: "), err
    assert word in err
    assert list(tmp_path.iterdir()) == []


def test_paper_out_that_is_a_file(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("keep")
    assert main(["paper", "--out", str(target), "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "--out" in err
    assert target.read_text() == "keep"


def test_run_paper_checks_the_scheduler_before_writing(tmp_path):
    from sonine._validate import ParameterError
    from sonine.paper import run_paper

    with pytest.raises(ParameterError, match="scheduler"):
        run_paper("quick", tmp_path / "out", scheduler="localhost")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("scale", ["quick", "full"])
def test_the_header_states_the_full_scale_cost(tmp_path, capsys, monkeypatch, scale):
    """`sonine paper --scale full` says what it will cost before it starts (the measured extrapolation)."""
    import sonine.paper
    from sonine._validate import ParameterError

    def stop(*args, **kwargs):
        raise ParameterError("stopped by the test")

    monkeypatch.setattr(sonine.paper, "run_paper", stop)
    assert main(["paper", "--scale", scale, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"sonine paper --scale {scale}" in err and "stopped by the test" in err
    assert ("expect about 1790-2050 tasks of 1.55e+08 collisions each" in err) == (scale == "full")
    assert list(tmp_path.iterdir()) == []


def test_the_full_scale_cost_follows_the_workers(tmp_path, capsys, monkeypatch):
    """The header's hours scale as 1/workers from the measured 2-worker cost (2.8-4.1 h)."""
    import sonine.paper
    from sonine._validate import ParameterError
    from sonine.paper import full_scale_hours, full_scale_task_collisions

    assert full_scale_task_collisions() == 1.55e8  # what each task of the measured full-scale runs did
    low, high = full_scale_hours(2)
    assert round(low, 1) == 2.8 and round(high, 1) == 4.1  # the README's extrapolation
    assert full_scale_hours(8) == pytest.approx((low / 4, high / 4))

    def stop(*args, **kwargs):
        raise ParameterError("stopped by the test")

    monkeypatch.setattr(sonine.paper, "run_paper", stop)
    for workers, text in ((2, "2.8-4.1 h with 2 local workers"), (8, "0.7-1 h with 8 local workers")):
        assert main(["paper", "--scale", "full", "--workers", str(workers), "--out", str(tmp_path / "o")]) == 2
        assert text in capsys.readouterr().err
    assert main(["paper", "--scale", "full", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "o")]) != 0
    assert "divided by its cores" in capsys.readouterr().err
