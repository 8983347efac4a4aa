"""The levers a solve's messages name: what to change when a constraint is left unmet (Section 5).

A path not walked to its end (Section 5.2) or a length no sequence reaches
(Section 4.1) is the footage's limit or the spec's: the messages say which
setting helps, not only where the walk stops. They name each setting in
the spec's words (its keys, and the ``extract`` command's flags), written
once here; a front end that calls them something else puts its own words in
their place (the Blender side: :func:`scene.solve.blender_words`), the way
:data:`core.extraction.options.CLI_CLEAN_PLATE` is translated.
"""

__all__ = ["LEVERS", "lever", "topdown_without_turns"]

#: each lever, in the spec's and the command line's words
LEVERS = {
    "turns": "re-extract the library with --turns 4 (turned copies walk every heading)",
    "max_length": "the actor's max_length",
    "min_length": "the actor's min_length",
    "length": "the actor's length",
    "start_sprite": "the actor's start_sprite",
    "end_sprite": "the actor's end_sprite",
    "tolerance": "the path's tolerance",
    "window": "the path's window",
    "transitions": "transitions found again with a lower --strictness (more transitions)",
    "time_limit": "a longer time limit (--time-limit, or the spec's optimizer time_limit)",
    "max_iterations": "more tries (--iterations, or the spec's optimizer max_iterations)",
}


def lever(name):
    """The words for lever ``name`` (a key of :data:`LEVERS`)."""
    return LEVERS[name]


def topdown_without_turns(library):
    """Whether ``library`` is footage seen from above that holds no turned copies.

    Such a library walks only the headings the subject happened to take;
    turned copies (``turns``, :mod:`core.extraction.options`) give every path
    a run that heads its way.

    Parameters
    ----------
    library : core.io.library.Library

    Returns
    -------
    bool
    """
    camera = getattr(library, "camera", None) or {}
    params = (getattr(library, "manifest", None) or {}).get("params") or {}
    return camera.get("model") == "topdown" and int(params.get("turns", 1) or 1) == 1
