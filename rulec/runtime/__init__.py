"""The runtime library that generated monitors import.

Only numpy and the standard library may be imported here (never the compiler, lark, z3, networkx or
jinja2), so that a generated package runs with `numpy` and `rulec.runtime` alone.
"""
