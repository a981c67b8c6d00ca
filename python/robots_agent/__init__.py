"""Robots written in Python, as their own processes in a `launch run`: write
`decide(look, input) -> Decision` and call `run(decide)`. See docs/wire-abi.md for the ABI and
README "Write a robot in Python"."""

from .abi import DOWN, LEFT, RIGHT, STAY, UP
from .look import Look, LookCell, Model, observe
from .runner import Decision, run

__all__ = ["Decision", "Look", "LookCell", "Model", "observe", "run", "STAY", "UP", "DOWN", "LEFT", "RIGHT"]
