"""The one error type that core raises for problems a user can fix."""

__all__ = ["VideoSpritesError", "Cancelled"]


class VideoSpritesError(Exception):
    """Bad input or an impossible request, with a message meant for a person.

    The message names the file, frame, actor or constraint concerned. The CLI
    prints it as one line; Blender operators report it with
    ``self.report({'ERROR'}, str(err))``.
    """


class Cancelled(Exception):
    """Raised inside long work when its cancel callback asked it to stop."""
