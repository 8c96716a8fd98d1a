"""User-facing errors: one line that names the file, field or parameter and what was expected."""


class ShadelabError(ValueError):
    """Bad input from a user (scene file, CLI argument, material spec).

    The CLI prints ``str(error)`` on one line and exits with code 2, without a traceback.
    """
