"""fuzzygen: Mamdani fuzzy controllers in YAML -> interpolation tables, C headers and a heap-free C core."""

__version__ = "0.1.0"

#: Version of the binary layout shared by the generated tables and the C core
#: (``FZ_TABLE_ABI`` in ``fz_table.h``). Bump it whenever a generated struct changes.
TABLE_ABI = 5

__all__ = ["__version__", "TABLE_ABI"]
