"""MJCF and mesh files of the robot, loadable in any stock MuJoCo viewer."""

from pathlib import Path

PATH = Path(__file__).resolve().parent
