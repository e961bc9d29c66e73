"""Parameter studies: designs of experiments over a scenario's parameters (``designs``)."""
