"""The paper's parts; each module registers ``STAGES: dict[str, StageFn]``."""
