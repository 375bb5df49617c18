"""The ``meii-model`` command line, installed as the package ``meii_model_cli``."""
