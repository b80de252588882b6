"""The exceptions of a run, and the one-line form of any exception for messages."""


class ConfigError(ValueError):
    """A bad config, expression or command-line value.

    The message is a single line that names the offending key in dotted form
    (for example ``parameters.alpha``) and says what is allowed, so the command
    line can print it as is, without a traceback.
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


def one_line(exc: BaseException) -> str:
    """``"TypeName: message"`` on one line (``"TypeName"`` when there is no message)."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
