"""One module per subcommand, each exposing a click command named ``command``.

``meii_model_cli.main.COMMANDS`` lists the names; a module is imported only when its
command is listed in the help or run.
"""
