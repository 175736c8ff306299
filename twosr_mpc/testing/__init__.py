"""Test oracles: independent numpy references and brute-force enumerations. Imported by the
tests and benchmarks only, never at run time."""
