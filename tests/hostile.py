"""Byte-level mutations of valid files, shared by the hostile-input suites."""

from __future__ import annotations

from hypothesis import strategies as st


def mutations():
    """(kind, position fraction, payload) for :func:`mutate`."""
    return st.tuples(st.sampled_from(["truncate", "insert", "overwrite", "delete", "duplicate"]),
                     st.floats(0, 1), st.binary(min_size=1, max_size=12))


def mutate(data: bytes, mutation) -> bytes:
    kind, where, payload = mutation
    i = int(where * len(data))
    if kind == "truncate":
        return data[:i]
    if kind == "insert":
        return data[:i] + payload + data[i:]
    if kind == "overwrite":
        return data[:i] + payload + data[i + len(payload):]
    if kind == "delete":
        return data[:i] + data[i + len(payload):]
    return data[:i] + data[i:i + len(payload)] * 2 + data[i + len(payload):]
