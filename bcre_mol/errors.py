"""The one exception type for bad user input."""


class ConfigError(ValueError):
    """A bad config, expression or command-line value.

    The message is a single line that names the offending key in dotted form
    (for example ``parameters.alpha``) and says what is allowed, so the command
    line can print it as is, without a traceback.
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
