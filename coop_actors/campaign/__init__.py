"""Fault-injection campaigns: grids of faults x seeds over real fleets, checked, summarised, replayed and shrunk."""
