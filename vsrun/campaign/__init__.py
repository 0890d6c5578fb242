"""The safety campaign's Hydra-free parts: the pass generator and the worker running one pass."""
