"""vsrun.outputs: what an episode leaves behind: Parquet tables, Rerun recordings, figures, summaries,
the viewer, atomic writes."""
