"""Placeholder: being written (issue 11)."""


def register():
    pass


def unregister():
    pass
