"""Symbolic derivation (``wmrsim.symbolic.derive``): the public home of
:mod:`wmrsim.teach.symbolic`."""

from wmrsim.teach.symbolic import Derivation, derive, numeric, rotation, spin_rows, symbols

__all__ = ["Derivation", "derive", "numeric", "rotation", "spin_rows", "symbols"]
