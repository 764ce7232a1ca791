"""Baselines on top of :mod:`bcast_env`: the scripted-policy benchmark (``bcast-bench``)."""
