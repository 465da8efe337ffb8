"""Stages shared by every experiment: simulate (or ingest) and report."""
