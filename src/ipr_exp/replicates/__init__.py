"""Replicates across seeds: aggregate a replicate sweep's per-seed results folders into
means, intervals, paired differences and the paper's claims with verdicts."""
