"""What the robot refuses of what it is given: a snapshot head that claims more cells than the
run's chunks hold, and a slot key left behind in the environment."""

import os

import pytest

from robots_agent import abi
from robots_agent.runner import AGENT_KEY_ENV, take_agent_key


def test_a_head_claiming_more_cells_than_the_chunks_hold_is_refused_clearly():
    per = abi.SNAPSHOT_CHUNK_CELLS
    assert abi.snapshot_chunks(0, 3) == 0
    assert abi.snapshot_chunks(per, 3) == 1
    assert abi.snapshot_chunks(3 * per, 3) == 3
    for cells in (3 * per + 1, 2**31, -1):
        with pytest.raises(ValueError, match="not a snapshot of this run"):
            abi.snapshot_chunks(cells, 3)


def test_the_slot_key_is_taken_out_of_the_environment():
    os.environ[AGENT_KEY_ENV] = "ab" * 32
    assert take_agent_key() == "ab" * 32
    assert AGENT_KEY_ENV not in os.environ
    assert take_agent_key() is None
