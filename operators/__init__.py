"""Operators: one user action per module. Each lists its classes in ``classes``."""
