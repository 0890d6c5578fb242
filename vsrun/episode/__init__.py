"""vsrun.episode: the episode core, free of Hydra: the control loop, its time series and its metrics."""
