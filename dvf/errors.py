"""Exceptions with a one-line message naming the offending key."""


class InputError(ValueError):
    """Bad input: a scene, sweep or option that dvf refuses before running.

    ``key`` names the offending key (dotted for nested tables, e.g.
    ``profile.hurst``, with ``[i]`` for list entries); ``str(err)`` is one line.
    The command line turns it into exit code 2 with nothing written.
    """

    def __init__(self, key, problem):
        self.key = key
        self.problem = problem
        super().__init__(f"{key}: {problem}" if key else problem)


class RunError(RuntimeError):
    """A run that started but could not finish (exit code 1 on the command line)."""
