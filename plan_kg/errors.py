"""The one exception type that the CLI prints as a plain ``Error: ...`` line."""


class PlanKGError(Exception):
    """A failure the user can act on: bad input, a missing file, an unknown name, an unreachable server."""
