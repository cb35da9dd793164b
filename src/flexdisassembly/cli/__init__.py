"""The ``flexdis`` command line."""
