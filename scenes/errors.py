"""Exceptions shared by every package of the bench.

Bad input (a broken mesh, a wrong unit, a corrupt recipe, a bad argument) raises
:class:`InputError` with a one-line message that names the input and says what was
expected. The command line turns it into exit status 2 without a traceback.
"""


class InputError(ValueError):
    """A user-supplied input is malformed; the message names it and what was expected."""


class MissingDependencyError(ImportError):
    """An optional heavy dependency is not installed; the message gives the install command."""
