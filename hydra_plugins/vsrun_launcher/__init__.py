"""Hydra launcher plugin ``hydra/launcher=vsrun`` (shipped with vsrun; the work is in vsrun.app.launcher)."""
