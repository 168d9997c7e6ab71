"""Datasets: one in-memory model (:mod:`boatbench.dataset.model`), loaders and writers per layout."""

from boatbench.dataset.model import BoxTable, Dataset, FrameTable, Video, VideoInfo

__all__ = ["BoxTable", "Dataset", "FrameTable", "Video", "VideoInfo"]
