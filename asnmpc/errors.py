"""The one exception type for a user's mistake: the CLI prints it as one line and exits non-zero."""


class UserError(Exception):
    """Bad input from the user (a file, a config value, a name): message names the thing and what was expected."""


class WorkerLost(UserError):
    """An environment worker died (its process killed, its node lost): the training stops with one line that
    says where it can be resumed from."""


class Interrupted(Exception):
    """The user stopped a command (Ctrl-C, SIGTERM): the CLI prints how to continue as one line and exits 130."""


def check_choice(name: str, value: object, choices) -> None:
    """Raise a ``UserError`` naming ``name`` and its ``choices`` unless ``value`` is one of them."""
    if value not in choices:
        raise UserError(f"{name}: expected one of {', '.join(map(str, choices))}, got '{value}'")
