"""The benchmarks behind `dsgnav bench NAME` (sim, dsg, policy, record, loop): each returns
the dict that the command prints as its last JSON line."""
