"""Adapters for the private parts of viser, mjviser and the C library, each kept in one place."""
