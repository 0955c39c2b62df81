"""The subcommands of `cdpr-drake`, each a small function over the library."""


def add_all(sub) -> None:
    pass
