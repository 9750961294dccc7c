"""The --eps grid parser and the shared parameter checks."""

import math

import numpy as np
import pytest

from sonine._validate import ParameterError, check_dim, check_particles, check_restitution, parse_eps


def test_paper_grid_is_exactly_91_values_without_drift():
    eps = parse_eps("0.1:1.0:0.01")
    assert len(eps) == 91
    expected = [float(f"{0.10 + 0.01 * i:.2f}") for i in range(91)]
    assert eps.tolist() == expected
    assert eps[0] == 0.1 and eps[-1] == 1.0


def test_value_and_list():
    assert parse_eps("0.5").tolist() == [0.5]
    assert parse_eps("0.5, 0.7,1").tolist() == [0.5, 0.7, 1.0]


@pytest.mark.parametrize(
    "text", ["0", "1.2", "nan", "inf", "-0.1", "a", "0.1:1", "0.1:1:0", "1:0.1:0.1", "0.1:1.0:0.03x", ""]
)
def test_bad_eps_is_one_line_naming_the_parameter(text):
    with pytest.raises(ParameterError) as err:
        parse_eps(text)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("eps")


def test_checks():
    assert check_restitution(1) == 1.0
    assert check_dim(2) == 2
    assert check_particles(1e5) == 100000
    for bad in (0, 1.0001, math.nan):
        with pytest.raises(ParameterError):
            check_restitution(bad)
    for bad in (1, 4, "x"):
        with pytest.raises(ParameterError):
            check_dim(bad)
    for bad in (1, 2.5, math.nan, -3):
        with pytest.raises(ParameterError):
            check_particles(bad)
    with pytest.raises(ParameterError, match="memory"):
        check_particles(10**12, maximum=10**9)
    assert np.all(parse_eps("0.2:0.4:0.1") == np.array([0.2, 0.3, 0.4]))


def test_a_range_too_long_is_refused_before_it_is_built():
    # 1e12 values would exhaust memory (a MemoryError traceback); one line naming the limit instead
    with pytest.raises(ParameterError, match="at most 1000001 values"):
        parse_eps("1e-12:1:1e-12")
    assert len(parse_eps("0.000001:1:0.000001")) == 1_000_000  # the finest grid a sweep can name
