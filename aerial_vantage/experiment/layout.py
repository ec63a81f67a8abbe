"""The layout of an output directory (``--out``) of ``batch`` and ``suite``: the names of its
files and folders, in one place for every module that writes or reads them.

    DIR/results.csv          one row per finished episode (written as episodes finish)
    DIR/summary.md           the summary (and its PNG plots beside it)
    DIR/summary.csv          a suite's per family x tracker statistics
    DIR/paired.md            a batch's paired statistics against --reference (and .csv)
    DIR/worlds/              the world files of generated or drawn episodes
    DIR/errors/              the traceback of each failed episode
    DIR/recordings/          the kept rerun recordings
    DIR/.batch.lock          held by the batch running there
"""

from __future__ import annotations

from aerial_vantage import bounds

RESULTS_NAME = "results.csv"
SUMMARY_NAME = "summary.md"
SUMMARY_CSV_NAME = "summary.csv"
FOREST_PNG_NAME = "paired_differences.png"
"""A suite's forest plot of the paired differences."""
PAIRED_MD = "paired.md"
PAIRED_CSV = "paired.csv"
"""A batch's paired statistics against its ``--reference`` tracker."""
WORLDS_DIR_NAME = "worlds"
ERRORS_DIR_NAME = "errors"
RECORDINGS_DIR_NAME = "recordings"
LOCK_NAME = ".batch.lock"
"""The lock file inside ``--out`` held by the batch running there."""


def episode_stem(world: str, tracker: str, seed: int) -> str:
    """``world__tracker__seed``: the file name (without suffix) of an episode's error log
    and recording, made of safe characters only (:func:`~aerial_vantage.bounds.safe_stem`)."""
    return bounds.safe_stem(world, tracker, seed)
