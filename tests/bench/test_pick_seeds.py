"""``bench pick --seeds``: the chosen placements' seeds, parsed strictly (a bad list is a one-line error)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from kejia_arm.bench.pick import _seed_list
from kejia_arm.errors import InputError


def test_seeds_and_ranges_in_the_order_given_each_once() -> None:
    assert _seed_list("5,1-3,2,10-10", 0) == [5, 1, 2, 3, 10]
    assert _seed_list(" 7 ", 0) == [7]
    assert _seed_list("", 0) == []


@pytest.mark.parametrize("bad", ["0", "3-1", "a", "1-b", "1,,2", "-4", "100001"])
def test_a_bad_seed_list_is_refused(bad: str) -> None:
    with pytest.raises(InputError, match="--seeds"):
        _seed_list(bad, 0)


def test_seeds_and_n_together_are_refused() -> None:
    with pytest.raises(InputError, match="not both"):
        _seed_list("1,2", 5)


def test_the_cli_says_why_in_one_line() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "kejia_arm.cli", "bench", "pick", "--runs", "0", "--seeds", "2-1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode in (1, 2), out
    lines = [x for x in out.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "--seeds" in lines[0], out.stderr


def test_the_widest_range_is_parsed_at_once() -> None:
    seeds = _seed_list("1-100000,5", 0)
    assert len(seeds) == 100000 and seeds[0] == 1 and seeds[-1] == 100000
