"""Parameter studies: designs of experiments over a scenario's parameters (``designs``) and
the sweep files that describe them (``spec``)."""
