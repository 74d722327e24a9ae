"""The ``autoop`` command line."""
