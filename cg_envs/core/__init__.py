"""Batch-first numpy simulation cores: one implementation of the rules for every view (``aii_sim``, ``hct_sim``)."""
