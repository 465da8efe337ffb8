"""Result tables: CSV for machines and Markdown for people, same stem (ARCHITECTURE 4.2)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ipr_exp.atomic_io import atomic_write_text


def write_table(df: pd.DataFrame, results_dir: Path, stem: str, floatfmt: str = ".4f") -> Path:
    """Write ``<stem>.csv`` and ``<stem>.md``; return the CSV path."""
    results_dir.mkdir(parents=True, exist_ok=True)
    csv = results_dir / f"{stem}.csv"
    atomic_write_text(csv, df.to_csv(index=False))
    atomic_write_text(results_dir / f"{stem}.md", to_markdown(df, floatfmt) + "\n")
    return csv


def to_markdown(df: pd.DataFrame, floatfmt: str = ".4f") -> str:
    return df.to_markdown(index=False, floatfmt=floatfmt)
