"""Worked examples of bringing your own environment (``docs/byo.md``): the user-side glue, importable by path."""
