"""Helpers the tests share: a lab on a toy simulation, HTTP and page helpers, paths.

No test module imports another; what two of them need lives here.
"""
