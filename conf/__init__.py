"""Hydra configs of wcrl, found as ``pkg://wcrl.conf``."""
