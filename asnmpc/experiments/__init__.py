"""Experiment layer: run folders, builders from config, and the commands' jobs."""
