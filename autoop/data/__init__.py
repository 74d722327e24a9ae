"""Recordings of operator sessions: the episode record, the LeRobotDataset v3 store, and CSV import."""

from autoop.data.episode import Episode, EpisodeMeta
from autoop.data.store import Dataset, DatasetWriter, append_episodes

__all__ = ["Dataset", "DatasetWriter", "Episode", "EpisodeMeta", "append_episodes"]
