"""The benches' NAME=VALUE options (``--set``, ``--fit``): one parser for all of them."""

import ast

__all__ = ["literals"]


def literals(items):
    """{name: value} from NAME=VALUE strings, each value a Python literal (or a bare word:
    that string), in order; a later NAME replaces an earlier one."""
    out = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            out[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[name] = value
    return out
