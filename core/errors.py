"""The error types that core raises for problems a user can fix."""

__all__ = ["VideoSpritesError", "SpecError", "Cancelled"]


class VideoSpritesError(Exception):
    """Bad input or an impossible request, with a message meant for a person.

    The message names the file, frame, actor or constraint concerned. The CLI
    prints it as one line; Blender operators report it with
    ``self.report({'ERROR'}, str(err))``. The fields let each front end point
    at the thing at fault (the panel selects the constraint row, the CLI names
    the spec key) without parsing the message.

    Attributes
    ----------
    path : str or None
        The file or folder concerned.
    actor : str or None
        The actor's name.
    constraint : int or None
        Index of the constraint in the spec's ``constraints`` list.
    constraint_id : str or None
        The constraint's ``id`` in the spec, when it has one (Blender sets it
        to the constraint row's id).
    """

    def __init__(self, message="", *, path=None, actor=None, constraint=None, constraint_id=None):
        super().__init__(message)
        self.path = path
        self.actor = actor
        self.constraint = constraint
        self.constraint_id = constraint_id


class SpecError(VideoSpritesError):
    """An animation spec that cannot be solved as given (raised while parsing it)."""


class Cancelled(Exception):
    """Raised inside long work when its cancel callback asked it to stop."""
