"""A run's results folder: the folder and its lock, the streamed signals, the files, the summary."""
