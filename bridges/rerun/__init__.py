"""rerun recording and live view of a run (see :mod:`bridges.rerun.recorder`)."""

from bridges.rerun.recorder import RerunRecorder, recording_summary

__all__ = ["RerunRecorder", "recording_summary"]
