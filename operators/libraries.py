"""Placeholder: being written (issue 11)."""

classes = ()
