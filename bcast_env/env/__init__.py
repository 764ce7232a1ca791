"""Env layer: the PettingZoo parallel/AEC env, the Gymnasium central view, rendering."""
