"""The course companion: the equations derived symbolically (:mod:`wmrsim.teach.symbolic`)."""
